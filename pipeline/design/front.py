"""Trade-offs: :func:`pareto_front` (NSGA-II over the pole-free coordinates) and
:func:`non_dominated`, the filter that keeps a front's non-dominated points."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from ..core.domain import SHAPES, WAYPOINTS
from ..errors import DesignError
from .evaluation import SEARCH_MARGIN, constraint_names, evaluate, evaluate_one, violation
from .goals import Goals
from .result import Design, violation_message
from .space import check_search, prepare
from .vias import batch_count, flatten, gather

__all__ = ["pareto_front", "non_dominated"]


def non_dominated(F) -> np.ndarray:
    """Mask of the rows of ``F`` (K, k) that no other row dominates (all <=, one <); minimised.

    Rows with NaN are dominated; of repeated rows the first is kept.
    """
    F = np.asarray(F, float)
    K = F.shape[0]
    keep = ~np.isnan(F).any(axis=1)
    for i in np.flatnonzero(keep):
        if not keep[i]:
            continue
        le = np.all(F <= F[i], axis=1) & keep
        dominates = le & np.any(F < F[i], axis=1)
        same = le & np.all(F == F[i], axis=1)
        same[: i + 1] = False
        if dominates.any():
            keep[i] = False
        keep &= ~same
    return keep[:K]


def nsga2_modules():
    """pymoo's ``NSGA2``, ``Problem`` and ``minimize``, imported on first use: pymoo takes ~1 s
    to import and only fronts need it."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    return NSGA2, Problem, minimize


def pareto_front(problem: dict, goals: Goals, *, size: int = 100, generations: int = 100,
                 seed: int = 0) -> Design:
    """Non-dominated designs for the two or three objectives of ``goals.pareto`` (NSGA-II).

    With ``k`` via points the front's via inputs are flat columns (``via_0 .. a_v_<k-1>``).
    The front holds only feasible designs (hard constraints as in
    :func:`pipeline.design.search.design`); when no feasible design is found the status is
    ``"infeasible"`` and the front holds the least violating ones.
    """
    NSGA2, Problem, minimize = nsga2_modules()
    t0 = time.perf_counter()
    if not goals.pareto:
        raise DesignError("pareto: pareto_front needs goals.pareto (two or three objectives)")
    check_search(size=size, generations=generations, seed=seed)
    decode, notes, searched, names, bounds = prepare(problem, goals)
    objs, cnames = list(goals.pareto), constraint_names(goals)
    count = [0]

    def run(X):
        count[0] += X.shape[0]
        p = decode(X)
        values, G = evaluate(p, goals, margin=SEARCH_MARGIN)
        F = np.stack([values[k] for k in objs], axis=1)
        return p, values, np.where(np.isfinite(F), F, 1e300), G

    if names:
        lo, hi = np.array(bounds).T

        class _Shape(Problem):
            def __init__(self):
                super().__init__(n_var=len(names), n_obj=len(objs), n_ieq_constr=len(cnames),
                                 xl=lo, xu=hi)

            def _evaluate(self, X, out, *args, **kwargs):
                _, _, out["F"], out["G"] = run(X)

        res = minimize(_Shape(), NSGA2(pop_size=size), ("n_gen", generations), seed=seed,
                       verbose=False)
        X = res.pop.get("X")
    else:
        X = np.zeros((1, 0))
    p, values, F, G = run(X)
    viol = violation(G)
    feasible = viol <= 0
    pick = feasible if feasible.any() else viol <= viol.min()
    keep = np.flatnonzero(pick)[non_dominated(F[pick])]
    keep = keep[np.argsort(F[keep, 0], kind="stable")]
    keys = (*WAYPOINTS, *SHAPES, *(("time_unit",) if "time_unit" in p else ()))  # a numeric unit
    front = pd.DataFrame(flatten({k: p[k][keep] for k in keys}))
    for k in dict.fromkeys([*objs, "overshoot", "j_peak", "a_peak", "v_peak", "da_tv", "dj_tv"]):
        front[k] = values[k][keep]
    front["violation"] = viol[keep]
    inputs = list(flatten({k: p[k][:1] for k in keys}))
    best = gather({c: float(front[c].iloc[0]) for c in inputs}, batch_count(p))
    best = {k: best[k] for k in keys}
    bv, bG = evaluate_one(best, goals)
    ok = bool(feasible.any()) and not notes
    message = "" if ok else violation_message(bG if not feasible.any() else np.minimum(bG, 0),
                                              cnames, bv, goals, notes)
    return Design(status="optimal" if ok else "infeasible", message=message, best=best,
                  values=bv, front=front.reset_index(drop=True), evaluations=count[0],
                  seconds=time.perf_counter() - t0, goals=searched)
