"""Hypothesis profiles: ``ci`` (derandomized: the same examples on every run and machine, so a
red CI is a real change, not a new draw) under CI, ``dev`` (twice the examples, random, with
the example database) elsewhere; ``HYPOTHESIS_PROFILE`` picks one.  A test's own ``@settings``
still wins over a profile (its example count stays what it states)."""

import inspect
import os
import signal

import pytest
from hypothesis import settings

#: A shell starts a background job (``pytest ... &`` in a script) with SIGINT ignored, and an
#: ignored signal stays ignored through fork and exec: every CLI process the tests start would
#: ignore a SIGINT until the package's first lines take it over, so a signal test's SIGINT
#: there was lost (seen at start + 0.15 s: SigIgn 0x1001006, exit 0). The tests' processes
#: start as a terminal's foreground command does, with SIGINT at its default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("dev", max_examples=2 * settings.default.max_examples)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev"))


@pytest.hookimpl(trylast=True)  # after the terminal reporter is registered
def pytest_configure(config):
    """The compiled kernels written to numba's cache once, here, before pytest-xdist starts its
    workers, where it has none (a fresh clone): else each worker, its zygote and their first
    CLI runs compiled them at the same time, ~15 s of CPU each."""
    if hasattr(config, "workerinput"):  # an xdist worker: its controller did it
        return
    from pipeline.core import kernels

    if not kernels.cached():
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line("compiling the kernels once into numba's cache (~15 s)")
        kernels.warm_up()


#: What a test's code (or a fixture or helper it uses) calls when it starts a process, a server
#: or a browser: such a test is ``slow`` whether or not it says so (``nox -s quick`` leaves it
#: out).
_STARTS = ("run_cli(", "subprocess.", "Popen(", "browser.", "serve(", "multiprocessing", "workers=2")


def _names(code) -> set[str]:
    """The global and attribute names a code object (and the functions defined in it) uses."""
    out = set(code.co_names)
    for const in code.co_consts:
        if inspect.iscode(const):
            out |= _names(const)
    return out


def _helpers(f) -> list:
    """The tests' own functions that ``f`` calls by name: its module's (``_report``) and those
    of the ``tests.`` modules it names (``runs.example_run``)."""
    names = _names(f.__code__)
    found = []
    for name in names:
        g = f.__globals__.get(name)
        if inspect.ismodule(g) and g.__name__.startswith("tests."):
            found += [getattr(g, n) for n in names if inspect.isfunction(getattr(g, n, None))]
        elif inspect.isfunction(g):
            found.append(g)
    return found


def _starts_something(item) -> bool:
    """Whether the test function, a fixture of the tests' own or a helper of theirs that those
    call (the whole chain) names one of :data:`_STARTS` in its source."""
    info = getattr(item, "_fixtureinfo", None)
    funcs = [getattr(item, "function", None)]
    funcs += [d.func for defs in (info.name2fixturedefs.values() if info else ()) for d in defs]
    funcs = [inspect.unwrap(f) for f in funcs if f is not None]
    seen = set()
    while funcs:
        f = funcs.pop()
        if f in seen or not (getattr(f, "__module__", "") or "").startswith("tests."):
            continue  # pytest's own fixtures (tmp_path, monkeypatch, ...), the package's code
        seen.add(f)
        try:
            src = inspect.getsource(f)
        except (OSError, TypeError):
            continue
        if any(s in src for s in _STARTS):
            return True
        funcs += [inspect.unwrap(g) for g in _helpers(f)]
    return False


#: The files that take longest (each file runs on one worker: ``--dist loadfile``), slowest
#: first, from ``--durations`` runs on 2 cores (2026-12-24, 25): scheduled before every other
#: file (``--no-loadscope-reorder`` keeps this order), so that no worker is left with one of
#: them while the other has nothing to do. The order changes when tests run, never what they do.
#: The web viewer's checks (software WebGL) are one file now, the longest (~70 s alone): first,
#: while the other worker starts on the next ones (two viewer files at once took ~2x as long
#: each).
FIRST = (
    "tests/e2e/test_viewer.py", "tests/run/test_reliability.py", "tests/run/test_runner.py",
    "tests/e2e/test_cli.py",
    "tests/core/test_kernels.py", "tests/core/test_numerics.py", "tests/core/test_time_unit.py",
    "tests/report/test_report.py", "tests/report/test_via_points.py",
    "tests/recording/test_recording.py", "tests/e2e/test_packaging.py",
    "tests/study/test_invalid_cases.py",
    "tests/design/test_time_unit.py", "tests/design/test_dynamics.py",
    "tests/e2e/test_export.py", "tests/baselines/test_fixed_time.py",
)


def _file_rank(item) -> int:
    path = item.nodeid.split("::", 1)[0]
    return FIRST.index(path) if path in FIRST else len(FIRST)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "slow" not in item.keywords and _starts_something(item):
            item.add_marker(pytest.mark.slow)
    items.sort(key=_file_rank)  # stable: a file's tests keep their order
