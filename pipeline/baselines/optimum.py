"""Exact 1-DOF time-optimal duration along a path under |v| <= v_max, |a| <= a_max.

For one joint, following a geometric path q(s) with a finite path speed sdot means moving
monotonically between the points where dq/ds = 0: at every such point the joint velocity
q'(s) * sdot is 0, so the joint is at rest there. These *breakpoints* are the start, the end, every
turning point (sign change of dq/ds) and every non-turning stationary point (an interior sample
where dq/ds is exactly 0). Between two consecutive breakpoints the time-optimal motion is the
rest-to-rest bang-bang profile (trapezoid or triangle), so the optimum is the sum of those times.
Time-optimal path parameterization (toppra) solves the same problem numerically: this closed form
is the reference it is checked against. As the ``optimal_path`` baseline (:func:`run_optimal_path`)
it gives the optimum along the homotopy's own path: a duration only.
"""

from __future__ import annotations

import numpy as np

from .case import BaselineCase
from .result import BaselineResult

__all__ = [
    "run_optimal_path",
    "DEFAULT_RTOL",
    "breakpoints",
    "optimal_duration",
    "path_optimal_duration",
    "optimal_times",
    "rest_to_rest_time",
    "time_along",
    "turning_points",
]

DEFAULT_RTOL = 1e-10
"""Default noise tolerance of :func:`breakpoints`, relative to the path's range ``ptp(q)``."""


def _check_limits(v_max, a_max):
    v = np.asarray(v_max, dtype=float)
    a = np.asarray(a_max, dtype=float)
    if np.any(~(v > 0)):
        raise ValueError(f"v_max must be > 0 (got {v_max!r})")
    if np.any(~(a > 0)):
        raise ValueError(f"a_max must be > 0 (got {a_max!r})")
    return v, a


def rest_to_rest_time(distance, v_max, a_max):
    """Time-optimal rest-to-rest time over a distance under |v| <= v_max, |a| <= a_max.

    ``D / v + v / a`` when ``D >= v**2 / a`` (trapezoid: the velocity limit is reached), else
    ``2 * sqrt(D / a)`` (triangle). The two branches agree at ``D = v**2 / a``. Exact.

    Parameters
    ----------
    distance : array_like
        Distance to travel; its sign is ignored.
    v_max, a_max : array_like
        Positive limits (``inf`` allowed). All three broadcast against each other.

    Returns
    -------
    numpy.ndarray or float
        The time, with the broadcast shape (a float for scalar input).

    Raises
    ------
    ValueError
        If a limit is not > 0 (or is nan).
    """
    v, a = _check_limits(v_max, a_max)
    d = np.abs(np.asarray(distance, dtype=float))
    d, v, a = np.broadcast_arrays(d, v, a)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        v_inf = np.isinf(v)
        a_inf = np.isinf(a)
        # D reaches the velocity limit iff D >= v^2/a (false when v = inf, true when a = inf).
        d_cruise = np.where(a_inf, 0.0, np.where(v_inf, np.inf, v * v / a))
        trapezoid = d / v + np.where(a_inf, 0.0, v / a)
        triangle = 2.0 * np.sqrt(d / a)
        out = np.where(d >= d_cruise, trapezoid, triangle)
        out = np.where(d == 0, 0.0, out)
    return out[()] if out.ndim == 0 else out


def time_along(d, distance, v_max, a_max):
    """When the rest-to-rest optimum over ``distance`` has covered ``d`` of it (0 <= d <= distance).

    The profile of :func:`rest_to_rest_time`: constant acceleration a_max over the first
    ``d_acc = min(v_max**2 / (2 a_max), distance / 2)``, cruise at v_max, the mirror image at the
    end. Exact; ``d`` is clipped to ``[0, |distance|]``. Broadcasts like
    :func:`rest_to_rest_time`.
    """
    v, a = _check_limits(v_max, a_max)
    D = np.abs(np.asarray(distance, dtype=float))
    x = np.clip(np.abs(np.asarray(d, dtype=float)), 0.0, D)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d_acc = np.minimum(np.where(np.isinf(v), np.inf, v * v / (2.0 * a)), D / 2.0)
        t_acc = np.sqrt(2.0 * d_acc / a)
        cruise = np.where(np.isinf(v), 0.0, (x - d_acc) / v)
        out = np.where(x <= d_acc, np.sqrt(2.0 * x / a),
                       np.where(x <= D - d_acc, t_acc + cruise,
                                rest_to_rest_time(D, v, a) - np.sqrt(2.0 * (D - x) / a)))
    return out[()] if out.ndim == 0 else out


def optimal_times(q, leg, points, v_max, a_max):
    """When the optimum through ``points`` (:func:`optimal_duration`) is at positions ``q``.

    ``leg[i]`` is the leg ``q[i]`` lies on (0: between ``points[0]`` and ``points[1]``); the time
    is that of the legs before plus :func:`time_along` the leg. Used to place toppra's
    gridpoints where the optimal motion spends its time and to find the segments where toppra
    loses it (:mod:`pipeline.baselines.toppra_path`).
    """
    p = np.asarray(points, dtype=float)
    leg = np.clip(np.asarray(leg, dtype=int), 0, p.size - 2)
    legs = np.abs(np.diff(p))
    start = np.concatenate([[0.0], np.cumsum(rest_to_rest_time(legs, v_max, a_max))])
    return start[leg] + time_along(np.asarray(q, dtype=float) - p[leg], legs[leg], v_max, a_max)


def _hermite_extreme(s0, s1, q0, q1, d0, d1, want_max):
    """Extreme value of the cubic Hermite segment (s0, q0, d0) -> (s1, q1, d1), or None."""
    h = s1 - s0
    if not h > 0:
        return None
    # p(u) on u in [0, 1]: p'(u) = A u^2 + B u + C with the Hermite basis in u.
    m0, m1 = d0 * h, d1 * h
    a3 = 2 * q0 - 2 * q1 + m0 + m1
    a2 = -3 * q0 + 3 * q1 - 2 * m0 - m1
    roots = np.roots([3 * a3, 2 * a2, m0]) if (a3 != 0 or a2 != 0) else np.array([])
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= 0) & (roots <= 1)]
    if roots.size == 0:
        return None
    vals = ((a3 * roots + a2) * roots + m0) * roots + q0
    return float(vals.max() if want_max else vals.min())


def _candidates(q, dq_ds, s):
    """Candidate breakpoints, in path order: (value, kind, sample index), kind 't' turn or 's'
    stationary."""
    out: list[tuple[float, str, int]] = []
    if dq_ds is not None:
        sg = np.sign(dq_ds)
        nz = np.flatnonzero(sg)
        zero_inner = np.flatnonzero(sg[1:-1] == 0) + 1
        flips = np.flatnonzero(sg[nz[1:]] != sg[nz[:-1]]) if nz.size > 1 else np.array([], int)
        events = [(int(k), "s", float(q[k])) for k in zero_inner]
        for f in flips:
            i, j = int(nz[f]), int(nz[f + 1])
            want_max = sg[i] > 0
            seg = q[i : j + 1]
            k = i + int(np.argmax(seg) if want_max else np.argmin(seg))
            val = float(q[k])
            if s is not None and j == i + 1:
                ext = _hermite_extreme(s[i], s[j], q[i], q[j], dq_ds[i], dq_ds[j], want_max)
                if ext is not None:
                    val = max(val, ext) if want_max else min(val, ext)
            events.append((k, "t", val))
        events.sort(key=lambda e: e[0])
        out = [(v, kind, k) for k, kind, v in events]
    else:
        dq = np.diff(q)
        sg = np.sign(dq)
        nz = np.flatnonzero(sg)
        if nz.size > 1:
            # interval i runs from sample i to i+1; a sign flip between nonzero intervals i < j
            # puts the extreme at one of the samples i+1..j (all equal if dq is 0 in between).
            flips = np.flatnonzero(sg[nz[1:]] != sg[nz[:-1]])
            runs = nz[1:] - nz[:-1]
            events = []
            for f in flips:
                i, j = int(nz[f]), int(nz[f + 1])
                seg = q[i + 1 : j + 1]
                k = i + 1 + int(np.argmax(seg) if sg[i] > 0 else np.argmin(seg))
                events.append((k, "t", float(q[k])))
            # plateaus (exact zero steps) between same-sign steps: non-turning stationary points
            for f in np.flatnonzero((sg[nz[1:]] == sg[nz[:-1]]) & (runs > 1)):
                k = int(nz[f]) + 1
                events.append((k, "s", float(q[k])))
            events.sort(key=lambda e: e[0])
            out = [(v, kind, k) for k, kind, v in events]
    return out


def breakpoints(q, dq_ds=None, s=None, *, turning=None, rtol=DEFAULT_RTOL, atol=0.0,
                return_index=False):
    """Positions where a 1-DOF path is at rest: start, turning and stationary points, end.

    Turning points are the sign changes of dq/ds (of the position steps if `dq_ds` is not given),
    located at the sample of extreme q between the sign change; with `s` and `dq_ds` the value is
    refined by the cubic Hermite interpolant of the bracketing interval (error O(h^4) instead of
    O(h^2)). Interior samples where `dq_ds` is exactly 0 without a sign change (rest, zero-slope
    inflection) are non-turning stationary points; without `dq_ds`, exact plateaus are. Noise:
    a reversal or stop closer than ``tol = max(atol, rtol * ptp(q))`` to the previous breakpoint
    is ignored (hysteresis), so rounding noise near a flat stretch creates no spurious breakpoints.
    Default ``rtol = 1e-10``: about 1e4 times float64 rounding, and ignoring a real reversal of
    that size underestimates the optimum by at most ``4 * sqrt(tol / a_max)``.

    Parameters
    ----------
    q : array_like, shape (m,)
        Path positions at increasing path parameter.
    dq_ds : array_like, shape (m,), optional
        Exact path derivative at the samples.
    s : array_like, shape (m,), optional
        The path parameter of the samples (only used to refine turning points).
    turning : array_like, optional
        Exact turning positions, in path order: used as given (no detection).
    rtol, atol : float
        Noise tolerance, see above.
    return_index : bool
        Also return the sample index of each breakpoint (its extreme sample; 0 and m - 1 at the
        ends): where the path is there (not with ``turning``).

    Returns
    -------
    numpy.ndarray, shape (k + 2,)
        ``[q[0], b_1, ..., b_k, q[-1]]``; with ``return_index`` also the indices (int, (k + 2,)).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 1 or q.size < 1:
        raise ValueError(f"q must be a 1-D array with at least one sample (got shape {q.shape})")
    if turning is not None:
        if return_index:
            raise ValueError("return_index needs detected breakpoints (not turning=...)")
        return np.concatenate([[q[0]], np.asarray(turning, dtype=float).ravel(), [q[-1]]])
    if q.size == 1:
        out = np.array([q[0], q[0]])
        return (out, np.zeros(2, int)) if return_index else out
    if dq_ds is not None:
        dq_ds = np.asarray(dq_ds, dtype=float)
        if dq_ds.shape != q.shape:
            raise ValueError(f"dq_ds must have the shape of q {q.shape} (got {dq_ds.shape})")
    if s is not None:
        s = np.asarray(s, dtype=float)
        if s.shape != q.shape:
            raise ValueError(f"s must have the shape of q {q.shape} (got {s.shape})")
    if not np.all(np.isfinite(q)):
        raise ValueError("q must be finite")
    tol = max(float(atol), float(rtol) * float(np.ptp(q)))

    # Hysteresis walk: B last confirmed breakpoint, E pending extreme in direction d.
    kept, where = [float(q[0])], [0]
    d = 0
    e_val, e_kind, e_idx = 0.0, "t", 0
    for val, kind, idx in [*_candidates(q, dq_ds, s), (float(q[-1]), "end", q.size - 1)]:
        if d == 0:
            if abs(val - kept[-1]) > tol:
                d = 1 if val > kept[-1] else -1
                e_val, e_kind, e_idx = val, kind, idx
        elif (val - e_val) * d >= 0:  # moving on beyond E
            if e_kind == "s" and abs(val - e_val) > tol:
                kept.append(e_val)  # a stop on the way
                where.append(e_idx)
            e_val, e_kind, e_idx = val, kind, idx
        elif abs(val - e_val) > tol:  # a real reversal at E
            kept.append(e_val)
            where.append(e_idx)
            d = -d
            e_val, e_kind, e_idx = val, kind, idx
    kept.append(float(q[-1]))
    where.append(q.size - 1)
    return (np.asarray(kept), np.asarray(where)) if return_index else np.asarray(kept)


def turning_points(q, dq_ds=None, s=None, *, rtol=DEFAULT_RTOL, atol=0.0):
    """Interior breakpoints of :func:`breakpoints` (turning and stationary positions)."""
    return breakpoints(q, dq_ds, s, rtol=rtol, atol=atol)[1:-1]


def optimal_duration(points, v_max, a_max):
    """Exact time-optimal duration through breakpoints, at rest at each of them.

    Parameters
    ----------
    points : array_like, shape (..., k)
        Breakpoint positions along the last axis: start, turning (and stationary) points, end.
        Waypoints that are not turning points of the path must not be included: the optimum
        passes them without stopping.
    v_max, a_max : array_like
        Positive limits, broadcast against ``points[..., 0]``.

    Returns
    -------
    numpy.ndarray or float
        Sum of :func:`rest_to_rest_time` over ``|diff(points)|``, shape ``points.shape[:-1]``.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim == 0:
        raise ValueError("points must have at least one axis")
    v, a = _check_limits(v_max, a_max)
    t = rest_to_rest_time(np.diff(p, axis=-1), v[..., None], a[..., None])
    out = np.sum(t, axis=-1)
    return out[()] if np.ndim(out) == 0 else out


def path_optimal_duration(q, v_max, a_max, dq_ds=None, s=None, *, rtol=DEFAULT_RTOL, atol=0.0):
    """Exact 1-DOF optimum along a sampled path: ``optimal_duration(breakpoints(...))``."""
    return float(optimal_duration(breakpoints(q, dq_ds, s, rtol=rtol, atol=atol), v_max, a_max))


def run_optimal_path(case: BaselineCase) -> BaselineResult:
    """The ``optimal_path`` baseline: the exact optimum along the case's homotopy path."""
    s, q, dq = case.path
    return BaselineResult(float(path_optimal_duration(q, case.v_max, case.a_max, dq_ds=dq, s=s)))
