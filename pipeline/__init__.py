"""IOSTV-HF via-point trajectories (Quiñonez et al., Appl. Sci. 2023, 13, 1142) and an
experiment pipeline around them.

Public API: :func:`solve` (one case), :func:`solve_batch` (arrays of cases), :class:`Solution`,
:class:`DomainError`, :class:`InfeasibleError`; the model's pure functions live in
:mod:`pipeline.model`, the closed-form shape rules in :mod:`pipeline.shapes`, automatic shape
design (goals, fronts) in :mod:`pipeline.design`, multi-joint motions in :mod:`pipeline.design.motion`.
"""

from .domain import DomainError, InfeasibleError, pole_bound
from .solvers import BatchSolution, Solution, predicted_iterations, solve, solve_batch

__all__ = [
    "BatchSolution",
    "DomainError",
    "InfeasibleError",
    "Solution",
    "pole_bound",
    "predicted_iterations",
    "solve",
    "solve_batch",
]

__version__ = "0.1.0"
