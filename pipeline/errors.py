"""The one family of errors a user of the pipeline can see.

Every error the package raises on purpose derives from :class:`PipelineError`, which carries the
exit code the command line uses (2: the input is wrong, 1: a run, recording or report failed)
and renders as one line per problem.  Batches never raise for one bad case: a case that fails
becomes a row with a status and a message (see ``docs/model.md`` and ``ARCHITECTURE.md``).
"""

from __future__ import annotations

__all__ = [
    "PipelineError",
    "DomainError",
    "InfeasibleError",
    "StudyError",
    "RobotError",
    "RunError",
    "RecordingError",
    "ReportError",
    "UsageError",
    "DesignError",
    "RunFailed",
    "MissingDependency",
    "Terminated",
    "one_line",
]


class PipelineError(Exception):
    """Base of every error the pipeline raises for a user.

    ``exit_code`` is what ``python -m pipeline`` exits with; :meth:`lines` is what it prints.
    """

    exit_code = 2
    #: Printed before each line by the command line (a study's lines name their file instead).
    prefix = "error: "

    def lines(self) -> list[str]:
        """The message, one line per problem (no traceback)."""
        return str(self).splitlines() or [type(self).__name__]


def _format(value) -> str:
    try:
        import numpy as np

        if isinstance(value, float | np.floating):
            return repr(float(value))
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    return repr(value)


class DomainError(PipelineError, ValueError):
    """An input outside the model's validity domain (``docs/model.md``, "Validity domain").

    Attributes
    ----------
    parameter : str
        The offending parameter's name (``"n"``, ``"a_v"``, ...).
    value : object
        The value given.
    allowed : str
        A human-readable statement of the allowed range.
    """

    def __init__(self, parameter: str, value, allowed: str):
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        super().__init__(f"{parameter} = {_format(value)} is outside the domain: {allowed}")


class InfeasibleError(PipelineError, ValueError):
    """A valid input with no via-point solution (r = 1 and via != final)."""


class StudyError(PipelineError, ValueError):
    """An invalid study file: ``problems`` holds one line per problem, ``str()`` joins them."""

    prefix = ""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))

    def lines(self) -> list[str]:
        return list(self.problems)


class RobotError(PipelineError, ValueError):
    """A robot file that is missing or malformed, or positions outside its range (one line)."""


class DesignError(PipelineError, ValueError):
    """A design problem or goal set that cannot be searched (a missing waypoint, unknown goals,
    search options out of range): one line naming the field, the value and what is allowed."""


class UsageError(PipelineError, ValueError):
    """A command-line request that cannot be met as asked (an unknown case id, a bad query)."""


class RunError(PipelineError, RuntimeError):
    """A run that cannot start or continue: the output directory holds another run, a
    different study, or the scheduler cannot be reached (exit code 2: nothing was run)."""


class RunFailed(PipelineError, RuntimeError):
    """A run that ended with chunks left unsolved (an I/O error writing their results or
    recordings): the complete chunks are kept and ``--resume`` redoes exactly the others."""

    exit_code = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the complete chunks are kept (exit code 143)."""


class RecordingError(PipelineError, RuntimeError):
    """A recording file that is missing, incomplete or rejected by ``rerun``."""

    exit_code = 1


class ExportError(PipelineError, RuntimeError):
    """An export file that could not be written (one line: the file and the reason)."""

    exit_code = 1


class ReportError(PipelineError, ValueError):
    """A run directory that cannot be reported on (one line: the path and what is missing)."""


#: Import names of dependencies whose pip name differs (pyproject.toml's ``dependencies``).
_PIP_NAMES = {"rerun": "rerun-sdk", "pinocchio": "pin", "example_robot_data": "example-robot-data"}


class MissingDependency(PipelineError, ImportError):
    """A module the package depends on is not installed in this Python (e.g. ``python -m
    pipeline`` in a shell whose Python is not the one ``nox`` installed the package into):
    one line naming it and how to install the package (exit code 2: nothing was run)."""

    def __init__(self, module: str):
        self.module = module
        pip = _PIP_NAMES.get(module, module)
        super().__init__(f"missing dependency {module!r} (pip package {pip}) in this Python "
                         "(python -m pipeline needs the package's dependencies): from the clone, "
                         "pip install -e .  (or use nox's environment: . .nox/paper/bin/activate)")

    @classmethod
    def of(cls, err: ImportError) -> MissingDependency | None:
        """The missing dependency behind ``err``; None when ``err`` is not a third-party module
        that is not installed (a module of the package itself, a broken extension)."""
        name = getattr(err, "name", None)
        if not isinstance(err, ModuleNotFoundError) or not name:
            return None
        top = name.split(".")[0]
        return None if top in ("pipeline", "") else cls(top)


def one_line(err: BaseException) -> str:
    """``"Type: first line of the message"``: how a failure is shown in a results row."""
    return (f"{type(err).__name__}: {err}".splitlines() or [type(err).__name__])[0]
