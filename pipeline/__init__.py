"""IOSTV-HF via-point trajectories (Quiñonez et al., Appl. Sci. 2023, 13, 1142) and an
experiment pipeline around them.

Public API: :func:`solve` (one case), :func:`solve_batch` (arrays of cases), :class:`Solution`,
:class:`DomainError`, :class:`InfeasibleError`; the model's pure functions live in
:mod:`pipeline.core.model`, the closed-form shape rules in :mod:`pipeline.core.shapes`, automatic
shape design (goals, fronts) in :mod:`pipeline.design`, multi-joint motions in
:mod:`pipeline.design.motion`.

The names are imported on first use, so that ``python -m pipeline`` starts without numpy
(a Ctrl-C during start-up is then one line, and ``--help`` is fast).
"""

import _signal  # the C module, loaded with the interpreter: ``signal`` would take ~1 ms to import
import sys as _sys

#: Signals that came while ``python -m pipeline`` started, before ``pipeline/__main__.py`` took
#: them over (it reports one in one line): runpy imports this package first, and a
#: KeyboardInterrupt raised here would be a traceback from runpy's frames. The handlers are set
#: by the package's first statements, so that the window where Python's own handler still holds
#: is a few bytecodes (a Ctrl-C there is Python's traceback, as before any of its lines ran).
_early_signals: list[int] = []
if _sys.argv[:1] == ["-m"] and _sys.orig_argv[_sys.orig_argv.index("-m") + 1:][:1] == ["pipeline"]:
    # argv[0] is "-m" while runpy locates the module: held from this package's first lines on
    for _s in (_signal.SIGINT, _signal.SIGTERM):
        _signal.signal(_s, lambda signum, frame: _early_signals.append(signum))  # handlers set

from importlib import import_module  # noqa: E402 (after the handlers, on purpose)

_EXPORTS = {
    "BatchSolution": "core.solvers",
    "DomainError": "errors",
    "InfeasibleError": "errors",
    "Solution": "core.solvers",
    "pole_bound": "core.domain",
    "predicted_iterations": "core.solvers",
    "solve": "core.solvers",
    "solve_batch": "core.solvers",
}

__all__ = sorted(_EXPORTS)

__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
