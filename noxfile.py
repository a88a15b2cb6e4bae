"""Sessions users run: ``nox -s tests``, ``lint``, ``paper``, ``sweep -- STUDY.toml``,
``report -- NAME``, ``bench``."""

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True


@nox.session
def tests(session):
    """The test suite (pytest + hypothesis; real toppra, Rerun, processes and Chromium)."""
    session.install("-e", ".[test]")
    session.run("python", "-m", "pytest", *session.posargs)


@nox.session
def lint(session):
    """ruff over the package, tests and noxfile."""
    session.install("ruff>=0.5")
    session.run("ruff", "check", "pipeline", "tests", "noxfile.py")


@nox.session
def paper(session):
    """The main job: the paper study's results, recordings and report."""
    session.install("-e", ".")
    session.run("python", "-m", "pipeline", "paper")
