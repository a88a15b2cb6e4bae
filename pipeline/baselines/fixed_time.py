"""The fixed-time baselines: how far the homotopy is from the smoothest motion through the same
waypoints at the same times (issue 25; docs/model.md, "Fixed-time bounds").

``least_velocity``, ``least_acceleration``, ``least_jerk``: the certified least peak
(:func:`pipeline.baselines.least_peak.least_peak`) of |v|, |a|, |j| over motions through the
case's waypoints at its times, starting at rest and meeting the end conditions the homotopy
meets; the ratio is the homotopy's peak over the bound (>= 1), ``inf`` where the homotopy is not
in the class (its velocity or acceleration jumps at a via time).  ``min_jerk``: the minimum-jerk
spline (:func:`pipeline.baselines.min_jerk.min_jerk_spline`); the ratio is the homotopy's
integral of j^2 over the spline's.  Each runs at the case's own times (``duration = t_s``), in
limits-first studies at the t_s found; a robot study's joints are rows of their own.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import one_line
from .case import BaselineCase
from .least_peak import least_peak
from .min_jerk import min_jerk_spline
from .result import BaselineResult
from .waypoints import waypoints

__all__ = ["FixedTimeResult", "end_condition", "run_least_velocity", "run_least_acceleration",
           "run_least_jerk", "run_min_jerk", "homotopy_jerk_cost", "own_ratio"]

#: A derivative at t_s counts as 0 below this fraction of its peak (as continuity does).
END_TOL = 1e-4
#: Why a ratio is inf: the homotopy is outside the class.
_OUTSIDE = {2: "the homotopy's velocity jumps at a via time (not C1): its acceleration is "
               "unbounded there, ratio inf",
            3: "the homotopy's acceleration jumps at a via time (not C2): its jerk is unbounded "
               "there, ratio inf"}


@dataclass(frozen=True)
class FixedTimeResult(BaselineResult):
    """A fixed-time baseline's result: its ``ratio`` (the homotopy's peak or int j^2 over the
    bound's; inf where the homotopy is outside the class) and its motion as piecewise
    polynomials: ``knots`` (switch and waypoint times, where its highest derivative may jump)
    and ``coefficients`` (cells, 6) of ``q`` in ``t - knots[cell]``; the results of a group are
    evaluated at once (:meth:`evaluate_batch`)."""

    ratio: float = np.nan
    knots: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    coefficients: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)), repr=False,
                                     compare=False)

    def evaluate(self, t, side=None) -> np.ndarray:
        """As :meth:`BaselineResult.evaluate`, a knot's one-sided limit from its own cell."""
        return self.evaluate_batch([self], np.atleast_1d(np.asarray(t, float))[None], side)[:, 0]

    @staticmethod
    def evaluate_batch(results, t: np.ndarray, side=None) -> np.ndarray:
        """Profiles ``(4, N, M)`` of ``N`` results at their times ``t`` (N, M), vectorized: the
        cells padded to the most any result has (zero-length cells at its last knot). At a knot
        ``side="left"`` takes the cell that ends there, else the one that starts there."""
        N, M = t.shape
        K = max(len(r.coefficients) for r in results)
        knots = np.empty((N, K + 1))
        coef = np.empty((N, K, 6))
        for i, r in enumerate(results):
            k = len(r.coefficients)
            knots[i, :k] = r.knots[:k]
            knots[i, k:K] = r.knots[k - 1]
            knots[i, K] = r.knots[k]
            coef[i, :k - 1] = r.coefficients[:k - 1]
            coef[i, k - 1:] = r.coefficients[k - 1]
        how = "left" if side == "left" else "right"
        cell = np.stack([np.searchsorted(knots[i], t[i], side=how) for i in range(N)]) - 1
        cell = np.clip(cell, 0, K - 1)
        rows = np.arange(N)[:, None]
        x = t - knots[rows, cell]
        c = coef[rows, cell]                                        # (N, M, 6)
        out = np.empty((4, N, M))
        for d in range(4):
            acc = np.zeros((N, M))
            for p in range(5, d - 1, -1):                           # Horner on the d-th derivative
                acc = acc * x + c[..., p] * (math.factorial(p) / math.factorial(p - d))
            out[d] = acc
        return out


def own_ratio(result: BaselineResult) -> float:
    """The ratio a fixed-time baseline computed itself (homotopy over bound)."""
    return float(getattr(result, "ratio", np.nan))


def _homotopy(case: BaselineCase, key: str) -> float:
    try:
        return float(case.homotopy.get(key, np.nan))
    except (TypeError, ValueError):
        return np.nan


def end_condition(case: BaselineCase) -> str:
    """The end conditions the homotopy meets at t_s: ``"va"`` (v = a = 0), ``"v"`` or
    ``"free"``, each derivative counted 0 below :data:`END_TOL` of its peak."""
    v, a = _homotopy(case, "v_end"), _homotopy(case, "a_end")
    vp, ap = _homotopy(case, "v_peak"), _homotopy(case, "a_peak")
    v0 = np.isfinite(v) and abs(v) <= END_TOL * max(vp, 1e-300)
    a0 = np.isfinite(a) and abs(a) <= END_TOL * max(ap, 1e-300)
    return ("va" if a0 else "v") if v0 else "free"


def _continuity_order(case: BaselineCase) -> int:
    """The homotopy's class at its via times: 2 (C2, or no via point), 1 (C1), 0 (C0)."""
    c = str(case.homotopy.get("continuity", "-"))
    return {"C0": 0, "C1": 1}.get(c, 2)


def _single_via_time(t) -> float:
    return float(t[1]) if t.size == 3 else np.nan


def _least(order: int, peak: str):
    def run(cases: Sequence[BaselineCase]) -> list[BaselineResult]:
        return [_least_one(c, order, peak) for c in cases]

    run.__name__ = run.__qualname__ = f"run_least_{peak[0]}"
    return run


def _least_one(case: BaselineCase, order: int, peak: str) -> BaselineResult:
    try:
        t, p = waypoints(case)
        end = end_condition(case)
        r = _cached(tuple(t), tuple(p), order, end)
    except Exception as err:  # a baseline failure is a status on its row, never fatal
        return BaselineResult(status=f"error: {one_line(err)}", extras={"end_condition": "", "note": ""})
    extras = {"bound": r.bound, "gap": r.gap, "solve_time": r.solve_time, "end_condition": end,
              "note": ""}
    if not r.ok:
        return BaselineResult(status=r.status, solve_time=r.solve_time, extras=extras)
    if order >= 2 and _continuity_order(case) < order - 1:
        ratio, extras["note"] = np.inf, _OUTSIDE[order]
    else:
        ratio = _homotopy(case, peak) / r.bound if r.bound > 0 else np.nan
    return FixedTimeResult(duration=float(t[-1]), status=r.status, solve_time=r.solve_time,
                           via_time=_single_via_time(t), extras=extras, ratio=ratio,
                           profile=r.motion.profile, knots=r.motion.knots,
                           coefficients=r.motion.coefficients())


@functools.lru_cache(maxsize=4096)
def _cached(t: tuple, p: tuple, order: int, end: str):
    """:func:`least_peak` once per waypoints, order and end condition in a worker: a sweep
    over shapes at fixed waypoints (a shape map) asks the same bound for every case."""
    return least_peak(np.array(t), np.array(p), order, end)


run_least_velocity = _least(1, "v_peak")
run_least_acceleration = _least(2, "a_peak")
run_least_jerk = _least(3, "j_peak")

def homotopy_jerk_cost(case: BaselineCase) -> float:
    """The homotopy's ``int j^2 dt``: its metric ``jerk_cost`` (:mod:`pipeline.core.jerk_cost`;
    inf where its acceleration jumps at a via time), nan where the case does not carry it."""
    return _homotopy(case, "jerk_cost")


def run_min_jerk(cases: Sequence[BaselineCase]) -> list[BaselineResult]:
    """The ``min_jerk`` baseline on a group: one batched solve per number of via points."""
    out: list[BaselineResult | None] = [None] * len(cases)
    groups: dict[int, list] = {}
    for i, c in enumerate(cases):
        try:
            t, p = waypoints(c)
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.diff(t) > 0)):
                out[i] = BaselineResult(status=f"n/a: waypoint times {np.round(t, 6).tolist()} "
                                               "must be finite and increase strictly",
                                        extras={"note": ""})
                continue
            groups.setdefault(t.size, []).append((i, t, p))
        except Exception as err:  # a baseline failure is a status on its row, never fatal
            out[i] = BaselineResult(status=f"error: {one_line(err)}", extras={"note": ""})
    for items in groups.values():
        start = time.perf_counter()
        spline = min_jerk_spline(np.stack([t for _, t, _ in items]),
                                 np.stack([p for _, _, p in items]))
        cost = spline.jerk_cost()
        seconds = (time.perf_counter() - start) / len(items)
        for n, (i, t, _) in enumerate(items):
            out[i] = _min_jerk_result(cases[i], spline, n, t, float(cost[n]), seconds)
    return out


def _min_jerk_result(case, spline, n, t, cost, seconds) -> BaselineResult:
    extras = {"cost": cost, "solve_time": seconds, "note": ""}
    try:
        h = homotopy_jerk_cost(case)
    except Exception as err:  # the ratio is lost, the spline stands
        h, extras["note"] = np.nan, f"homotopy's int j^2: {one_line(err)}"
    if h == np.inf:
        extras["note"] = _OUTSIDE[3].replace("ratio inf", "its int j^2 is infinite, ratio inf")
    return FixedTimeResult(duration=float(t[-1]), status="ok", solve_time=seconds,
                           via_time=_single_via_time(t), extras=extras,
                           ratio=h / cost if cost > 0 else np.nan,
                           profile=lambda x, s=spline, k=n: s.profile(x, k),
                           knots=t.copy(), coefficients=spline.c[n])
