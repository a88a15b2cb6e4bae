"""Hypothesis profiles: ``ci`` (derandomized: the same examples on every run and machine, so a
red CI is a real change, not a new draw) under CI, ``dev`` (twice the examples, random, with
the example database) elsewhere; ``HYPOTHESIS_PROFILE`` picks one.  A test's own ``@settings``
still wins over a profile (its example count stays what it states)."""

import inspect
import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("dev", max_examples=2 * settings.default.max_examples)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev"))


#: What a test's code (or a fixture it uses) calls when it starts a process, a server or a
#: browser: such a test is ``slow`` whether or not it says so (``nox -s quick`` leaves it out).
_STARTS = ("run_cli(", "subprocess.", "Popen(", "browser.", "serve(", "multiprocessing", "workers=2")


def _starts_something(item) -> bool:
    """Whether the test function or a fixture of the tests' own (its whole closure) names one of
    :data:`_STARTS` in its source."""
    info = getattr(item, "_fixtureinfo", None)
    funcs = [getattr(item, "function", None)]
    funcs += [d.func for defs in (info.name2fixturedefs.values() if info else ()) for d in defs]
    for f in funcs:
        if not (getattr(f, "__module__", "") or "").startswith("tests."):
            continue  # pytest's own fixtures (tmp_path, monkeypatch, ...)
        try:
            src = inspect.getsource(f)
        except (OSError, TypeError):
            continue
        if any(s in src for s in _STARTS):
            return True
    return False


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "slow" not in item.keywords and _starts_something(item):
            item.add_marker(pytest.mark.slow)
