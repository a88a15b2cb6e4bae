"""Objectives and hard constraints of candidate designs, vectorized over the candidates.

A candidate is solved (:func:`pipeline.core.solvers.solve_batch`) and measured by the compiled
metrics (:func:`pipeline.core.metrics.step_metrics`: the values of
:func:`pipeline.core.metrics.trajectory_metrics`, ~10x faster); the constraints are no
overshoot, the joint limits and the position range, relative, feasible where ``<= 0``.  The
``ratio`` objective compares ``t_s`` with the exact 1-DOF time-optimal duration along the same path
(:func:`pipeline.baselines.optimum.path_optimal_duration`).

With ``k`` via points (via inputs ``(K, k)``) the metrics are
:func:`pipeline.core.metrics.multi_via_metrics`'s: peaks and overshoot over every segment, the jumps
the largest of the via points (docs/model.md, "13.y Designs through k via points").
"""

from __future__ import annotations

import math

import numpy as np

from ..baselines import path_optimal_duration
from ..core.domain import INPUTS, in_domain, model_times
from ..core.metrics import step_metrics
from ..core.paths import case_path
from ..core.solvers import metrics_in_seconds, solve_batch
from .goals import OBJECTIVES, Goals
from .vias import batch_count, row

__all__ = ["OVERSHOOT_TOL", "LIMIT_SLACK", "SEARCH_MARGIN", "SEARCH_SAMPLES", "SEARCH_REFINE",
           "FINAL_SAMPLES", "FINAL_REFINE", "evaluate", "evaluate_one", "search_metrics",
           "constraint_names", "violation"]

#: Overshoot at most this times the waypoint span counts as none.
OVERSHOOT_TOL = 1e-9
#: Relative slack on the limits (rounding of the refined peaks).
LIMIT_SLACK = 1e-9
#: The search holds the limits with this relative margin: at an optimum on a limit its coarse
#: peaks (SEARCH_SAMPLES, SEARCH_REFINE) can lie ~1e-7 below the full-sampling peaks of the final
#: check, which then reported a design that touches its limit as infeasible.
SEARCH_MARGIN = 1e-6
#: Samples per side of t_v and golden-section steps per extremum the samples do not resolve
#: while searching (the final designs are re-evaluated with the defaults of
#: :func:`pipeline.core.metrics.trajectory_metrics`).
SEARCH_SAMPLES = 101
SEARCH_REFINE = 12
FINAL_SAMPLES = 501
FINAL_REFINE = 40

#: Metrics :func:`evaluate` returns besides the objectives (``S_v`` last).
_METRICS = ("overshoot", "v_peak", "a_peak", "j_peak", "dv_tv", "da_tv", "dj_tv", "v_end",
            "a_end", "jerk_max", "jerk_min", "q_min", "q_max", "S_v")


def _span(p) -> np.ndarray:
    """The largest move between consecutive waypoints."""
    if p["via"].ndim == 2:
        path = np.concatenate([p["q0"][:, None], p["via"], p["final"][:, None]], axis=1)
        return np.abs(np.diff(path, axis=1)).max(axis=1)
    return np.maximum(np.abs(p["via"] - p["q0"]), np.abs(p["final"] - p["via"]))


def search_metrics(goals: Goals, scale_goals: Goals | None = None) -> tuple[str, ...]:
    """The peak metrics a single-objective search reads of ``goals``: its objective's and its
    constraints' (and, with ``scale_goals``, the peaks of their limits, which ``lambda*`` is
    taken of): the extrema the others need are not searched (:func:`evaluate`'s ``targets``)."""
    out = [goals.minimize]
    if goals.minimize == "ratio":
        out += ["v_peak", "a_peak"]
    if goals.no_overshoot:
        out.append("overshoot")
    out += [peak for limit, peak in _LIMITS if math.isfinite(getattr(goals, limit))]
    out += [k for k in ("q_min", "q_max") if math.isfinite(getattr(goals, k))]
    if scale_goals is not None:
        out += [peak for limit, peak in _LIMITS if math.isfinite(getattr(scale_goals, limit))]
    return tuple(dict.fromkeys(out))


#: Each limit of a goal set and the peak it bounds.
_LIMITS = (("v_max", "v_peak"), ("a_max", "a_peak"), ("j_max", "j_peak"))


def evaluate(params: dict, goals: Goals, samples: int = SEARCH_SAMPLES,
             refine: int = SEARCH_REFINE, margin: float = 0.0, targets=None):
    """Objectives and constraint values of candidate designs.

    Parameters
    ----------
    params : dict of str to ndarray, shape (K,)
        Model inputs (``q0, via, final, t_v, t_s, n, a, n_v, a_v``).
    goals : Goals
    samples, refine : int
        Samples per side and refinement steps of the extrema
        (:func:`pipeline.core.metrics.trajectory_metrics`).
    margin : float
        Relative margin below the limits (the search uses :data:`SEARCH_MARGIN`).
    targets : sequence of str, optional
        Only the peaks these metrics need are searched (:func:`search_metrics`); the metrics
        no target gives are NaN.  None: all.

    Returns
    -------
    values : dict of str to ndarray (K,)
        Every :data:`OBJECTIVES` entry (NaN where the candidate has no trajectory), the metrics
        and ``S_v``.
    G : ndarray, shape (K, c)
        Constraint values, feasible where ``<= 0`` (overshoot and limits, relative); columns
        named by :func:`constraint_names`.
    """
    with np.errstate(all="ignore"):  # extreme candidates overflow to inf/NaN: infeasible
        return _evaluate(params, goals, samples, refine, margin, targets)


def _evaluate(params, goals, samples, refine, margin=0.0, targets=None):
    p = {k: np.asarray(v, float) for k, v in params.items()}
    K = p["q0"].shape[0]
    values = {k: np.full(K, np.nan) for k in OBJECTIVES}
    metrics = {k: np.full(K, np.nan) for k in _METRICS}
    if batch_count(p):
        metrics["S_v"] = np.full(p["via"].shape, np.nan)
    if _compiled(p, goals):
        ok, m, S_v = _measure_compiled(p, samples, refine, targets)
        if ok.any():
            for k in _METRICS[:-1]:
                metrics[k][ok] = m[k]
            metrics["S_v"][ok] = S_v.reshape(-1, *metrics["S_v"].shape[1:])
    else:
        ok = _measure_solved(p, goals, samples, refine, targets, metrics, values)
    for k in ("j_peak", "a_peak", "v_peak", "overshoot"):
        values[k] = metrics[k]
    for k in ("da_tv", "dj_tv"):
        values[k] = np.abs(metrics[k])
    values["t_s"] = np.where(ok, p["t_s"], np.nan)
    values.update({k: v for k, v in metrics.items() if k not in values})
    return values, _constraints(values, p, goals, ok, margin)


def _compiled(p, goals) -> bool:
    """Whether the candidates take :func:`_measure_compiled`: one via point (given, or a
    sequence of one: the same search), and no ``ratio`` objective (its optimum needs each
    candidate's path).  With a time unit too: one code path whatever the unit, so a unit of 1
    (or ``2^e`` at times ``2^e t``) gives the search of no unit to the bit on any CPU (numpy's
    and the kernel's exp and log may differ in the last bit, e.g. on AVX-512 machines)."""
    return (batch_count(p) <= 1 and "ratio" not in goals.objectives
            and bool(np.isfinite(p["via"]).all()))


def _measure_compiled(p, samples, refine, targets):
    """``(ok, metrics of the ok candidates, their S_v)``: the domain test, the closed form and
    the terms in one compiled pass (:func:`pipeline.core.kernels.solved_one_via`: the operations of
    :func:`pipeline.core.solvers.solve_batch`, equal to a few ulps), then the compiled metrics.  A
    time unit: the pass at the model times (:func:`pipeline.core.domain.model_times`), the domain
    of the times in seconds too (:func:`pipeline.core.domain.in_domain`), the metrics in seconds
    (:func:`pipeline.core.solvers.metrics_in_seconds`), as ``solve_batch`` and its metrics do."""
    from ..core import kernels  # numba: kept out of ``python -m pipeline --help``

    if "time_unit" in p:  # one per candidate
        p = {**p, "time_unit": np.broadcast_to(p["time_unit"], p["q0"].shape)}
    m = model_times({k: v[:, 0] if v.ndim == 2 else v for k, v in p.items()})  # k = 1: (K,)
    # writable C arrays: one compiled signature (a view would compile another, seconds)
    ok, S_v, *terms = kernels.solved_one_via(*(np.require(m[k], float, "CW") for k in INPUTS))
    if "time_unit" in p:
        ok &= in_domain(p)
    if not ok.any():
        return ok, {}, S_v[ok]
    q = m
    if not ok.all():
        q = {k: m[k][ok] for k in ("q0", "via", "final", "t_v", "t_s", "time_unit") if k in m}
        terms = [x[ok] for x in terms]
    out = step_metrics(tuple(terms), q["t_v"], q["t_s"], q["q0"], q["via"], q["final"],
                       samples=samples, refine=refine, targets=targets)
    if "time_unit" in q:
        out = metrics_in_seconds(out, q["time_unit"])
    return ok, out, S_v[ok]


def _measure_solved(p, goals, samples, refine, targets, metrics, values) -> np.ndarray:
    """The candidates solved by :func:`pipeline.core.solvers.solve_batch` and measured: their
    metrics (and ``ratio``) written into ``metrics`` and ``values``; returns the ok mask."""
    ok = in_domain(p)
    if not ok.any():
        return ok
    b = solve_batch({k: v[ok] for k, v in p.items()}, checked=True)
    good = np.flatnonzero(ok)[b.status == "exact"]
    ok[:] = False
    ok[good] = True
    if good.size:
        exact = b.status == "exact"
        bb = b if exact.all() else b.subset(exact)
        m = _measure(bb, samples, refine, targets)
        for k in _METRICS[:-1]:
            metrics[k][good] = m[k]
        metrics["S_v"][good] = bb.S_v
        if "ratio" in goals.objectives:
            values["ratio"][good] = _ratio(bb, m, goals)
    return ok


def _measure(bb, samples, refine, targets=None):
    """The metrics of solved candidates (the compiled path); of ``k`` via points the overall
    ones, and the jump of largest magnitude over the via points for ``dv_tv, da_tv, dj_tv``."""
    m = bb.metrics(samples, refine, targets)
    if bb.multi:
        for key in ("dv_tv", "da_tv", "dj_tv"):
            jumps = np.asarray(m[key], float)
            m[key] = np.take_along_axis(jumps, np.abs(jumps).argmax(axis=1)[:, None], 1)[:, 0]
    return m


def evaluate_one(params: dict, goals: Goals):
    """:func:`evaluate` of one design at the full sampling of
    :func:`pipeline.core.metrics.trajectory_metrics`: ``(values as floats, constraint row)``."""
    values, G = evaluate({k: np.asarray(v, float)[None] for k, v in params.items()}, goals,
                         FINAL_SAMPLES, FINAL_REFINE)
    return row(values, 0), G[0]


def constraint_names(goals: Goals) -> list[str]:
    """Names of the columns of the constraint array of :func:`evaluate`."""
    names = ["trajectory"]
    if goals.no_overshoot:
        names.append("overshoot")
    names += [k for k in ("v_max", "a_max", "j_max") if math.isfinite(getattr(goals, k))]
    names += [k for k in ("q_min", "q_max") if math.isfinite(getattr(goals, k))]
    return names


def _constraints(values, p, goals, ok, margin=0.0):
    cols = [np.where(ok, -1.0, 1.0)]  # a candidate without a trajectory is infeasible
    if goals.no_overshoot:
        cols.append(values["overshoot"] / np.maximum(_span(p), 1e-300) - OVERSHOOT_TOL)
    for k, peak in _LIMITS:
        limit = getattr(goals, k)
        if math.isfinite(limit):
            cols.append(values[peak] / (limit * (1 + LIMIT_SLACK - margin)) - 1.0)
    span = np.maximum(_span(p), 1e-300)
    if math.isfinite(goals.q_min):
        cols.append((goals.q_min - values["q_min"]) / span)
    if math.isfinite(goals.q_max):
        cols.append((values["q_max"] - goals.q_max) / span)
    G = np.stack(cols, axis=1)
    return np.where(np.isnan(G), 1e3, G)


def _ratio(bb, m, goals):
    """``t_s / T*``, T* the exact 1-DOF optimum along the candidate's path, under the goal's
    limits where given and the candidate's own peaks otherwise (as the results tables do)."""
    q = bb.inputs
    out = np.full(q["t_s"].shape, np.nan)
    for i in range(out.size):
        v = goals.v_max if math.isfinite(goals.v_max) else m["v_peak"][i]
        a = goals.a_max if math.isfinite(goals.a_max) else m["a_peak"][i]
        s, pos, dq = case_path(bb, i)
        try:
            out[i] = q["t_s"][i] / path_optimal_duration(pos, v, a, dq_ds=dq, s=s)
        except ValueError:
            pass
    return out


def violation(G) -> np.ndarray:
    """Total violation per candidate of a constraint array ``G`` (K, c): 0 where feasible."""
    return np.maximum(G, 0.0).sum(axis=1)
