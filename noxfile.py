"""Sessions users run.

    nox -s tests                  the test suite (pytest + hypothesis; real toppra, Rerun, Chromium)
    nox -s lint                   ruff
    nox -s paper                  the main job: the paper study's results, recordings and report
                                  (and the design study against the article's shapes)
    nox -s sweep -- STUDY.toml    run any study (extra arguments go to `python -m pipeline run`)
    nox -s report -- NAME         the report of data/NAME into reports/NAME
    nox -s bench                  benchmarks (figures printed)
"""

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True


@nox.session
def tests(session):
    """The test suite."""
    session.install("-e", ".[test]")
    session.run("python", "-m", "pytest", *session.posargs, env={"CI": "1"})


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
