"""Sessions users run.

    nox -s tests                  the whole test suite, CI's (pytest + hypothesis; real toppra,
                                  Rerun, Chromium; on every core: pytest-xdist)
    nox -s quick                  the unit tests: no processes, servers or browser (-m "not slow")
    nox -s cpu_targets            the kernel and design tests again under other CPU targets: numba
                                  for a generic x86-64, numpy without AVX-512, both (CI runs it)
    nox -s lint                   ruff
    nox -s paper                  the main job: the paper study's results, recordings and report
                                  (and the design study against the article's shapes)
    nox -s sweep -- STUDY.toml    run any study (extra arguments go to `python -m pipeline run`)
    nox -s report -- NAME         the report of data/NAME into reports/NAME
    nox -s bench                  benchmarks (figures printed)
"""

import os

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True
#: uv where it is installed (``pip install uv``): a session's environment in ~15 s instead of
#: ~65 s with pip, the same versions; else virtualenv and pip.
nox.options.default_venv_backend = "uv|virtualenv"
#: uv compiles the installed modules to bytecode, as pip does (else every module compiles at its
#: first import, and pytest shows the DeprecationWarnings of toppra's docstrings then).
os.environ.setdefault("UV_COMPILE_BYTECODE", "1")


#: pytest-xdist: a worker per core, each test file on one worker (its module fixtures, the
#: expensive runs several tests share, are made once).
PARALLEL = ("-n", "auto", "--dist", "loadfile", "--no-loadscope-reorder")  # tests/conftest.py: FIRST

#: Bytecode on for the test runs, whatever the machine says (images of this kind set
#: PYTHONDONTWRITEBYTECODE=1): pytest then keeps its assertion rewrite of each test module
#: (collecting the suite took each worker 11 s, 4 s with the rewrites kept), and the CLI
#: processes the tests start load the package's bytecode instead of compiling its source.
BYTECODE = {"PYTHONDONTWRITEBYTECODE": ""}


@nox.session
def tests(session):
    """The whole test suite (CI's): hypothesis's ``ci`` profile, derandomized."""
    session.install("-e", ".[test]")
    session.run("python", "-m", "pytest", *PARALLEL, *session.posargs, env={"CI": "1", **BYTECODE})


@nox.session
def quick(session):
    """The unit tests between edits: no processes, servers or browser (``-m "not slow"``), with
    hypothesis's ``dev`` profile (random examples, twice as many) unless HYPOTHESIS_PROFILE says."""
    session.install("-e", ".[test]")
    session.run("python", "-m", "pytest", *PARALLEL, "-m", "not slow", *session.posargs, env=BYTECODE)


#: The tests that compare the compiled kernels with numpy, or designs made along both (issue 23).
CPU_TARGET_TESTS = ("tests/core/test_kernels.py", "tests/core/test_metrics.py",
                    "tests/design/test_design.py", "tests/design/test_time_unit.py",
                    "tests/design/test_via_points.py")
#: numpy's SIMD feature groups of AVX-512 (numpy >= 2.3 names them X86_V4, AVX512_*).
_AVX512 = ("X86_V4", "AVX512")
#: The optimizations numpy dispatches to on this CPU.
_FOUND = ("import numpy._core._multiarray_umath as m; "
          "print(' '.join(f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)))")

#: What a run's numpy and numba compile for (the log shows the settings took).
_TARGETS = ("import numba, numpy._core._multiarray_umath as m; "
            "print('numpy dispatches to', [f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)]"
            ", '- numba compiles for', numba.config.CPU_NAME or 'the host')")


@nox.session
def cpu_targets(session):
    """:data:`CPU_TARGET_TESTS` (or the tests given) under numba's generic x86-64 target, numpy's
    dispatch without AVX-512 (as on an AVX2 machine) and both: a difference between CPUs fails
    here, not on a new machine.  numba's cache keys its machine code by CPU name and features,
    so the generic build is compiled once beside the host's (never loaded for it)."""
    session.install("-e", ".[test]")
    tests = session.posargs or CPU_TARGET_TESTS
    dispatch = session.run("python", "-c", _FOUND, silent=True,
                           env={"NPY_DISABLE_CPU_FEATURES": None}).split()  # None: unset
    off = " ".join(f for f in dispatch if f.startswith(_AVX512))
    if not off:
        session.log("numpy dispatches no AVX-512 code on this CPU: its runs are the host's")
    generic, host = {"NUMBA_CPU_NAME": "generic"}, {"NUMBA_CPU_NAME": None}
    numpy_avx2 = {"NPY_DISABLE_CPU_FEATURES": off or None}
    for name, env in (("numba generic", {**generic, "NPY_DISABLE_CPU_FEATURES": None}),
                      ("numpy without AVX-512", {**host, **numpy_avx2}),
                      ("both", {**generic, **numpy_avx2})):
        session.log(f"{name}: {env}")
        session.run("python", "-c", _TARGETS, env=env)
        session.run("python", "-m", "pytest", "-q", *PARALLEL, *tests, env={"CI": "1", **BYTECODE, **env})


@nox.session
def lint(session):
    """ruff over the package, tests, benchmarks and noxfile."""
    session.install("ruff>=0.5")
    session.run("ruff", "check", "pipeline", "tests", "benchmarks", "noxfile.py")


@nox.session
def paper(session):
    """The paper study from scratch: data/paper (results, recordings) and reports/paper, then the
    designs against the article's shapes: data/design-article and reports/design-article."""
    session.install("-e", ".")
    session.run("python", "-m", "pipeline", "paper")
    session.run("python", "-m", "pipeline", "run", "studies/paper.toml", "--force", env={"CI": "1"})
    session.run("python", "-m", "pipeline", "report", "paper")
    # issue 5: designs for the article's waypoints against its hand-tuned shapes
    session.run("python", "-m", "pipeline", "run", "studies/design-article.toml", "--force",
                env={"CI": "1"})
    session.run("python", "-m", "pipeline", "report", "design-article")


@nox.session
def sweep(session):
    """Run a study: nox -s sweep -- studies/fig8-shape-map.toml [--workers N ...]."""
    if not session.posargs:
        session.error("usage: nox -s sweep -- STUDY.toml [run options]")
    session.install("-e", ".")
    session.run("python", "-m", "pipeline", "run", *session.posargs, env={"CI": "1"})


@nox.session
def report(session):
    """Build reports/NAME from data/NAME: nox -s report -- NAME."""
    if not session.posargs:
        session.error("usage: nox -s report -- NAME")
    session.install("-e", ".")
    session.run("python", "-m", "pipeline", "report", *session.posargs)


@nox.session
def bench(session):
    """Benchmarks: per-case solver costs as ratios, sweep throughput, recording size."""
    session.install("-e", ".")
    session.run("python", "benchmarks/bench.py", *session.posargs, env={"CI": "1"})
