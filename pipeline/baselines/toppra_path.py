"""Time-optimal retiming of a 1-DOF path with toppra (|v| <= v_max, |a| <= a_max): a sampled path
(:func:`retime_path`, the ``toppra_path`` baseline) or the clamped spline through the waypoints
(:func:`retime_waypoints`, ``toppra_waypoints``); :func:`run_toppra_path` and
:func:`run_toppra_waypoints` run them as baselines.

The measures that make toppra reliable here (dimensionless units, sd^2 cap, trimmed flat ends,
free sd at rest ends, kinks, retries) are in :mod:`pipeline.baselines.toppra_setup`; every
result carries the exact optimum of the same samples (``optimum``) to compare with.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from .case import BaselineCase
from .optimum import breakpoints, optimal_duration
from .result import BaselineResult
from .toppra_motion import Motion, core_motion, evaluate_motion, motion_peaks, motion_segments, rest_motion
from .toppra_setup import (
    DEFAULT_GRIDPOINTS,
    LIMIT_FACTOR,
    TRIM_RTOL,
    kink_cuts,
    scaled_pieces,
    solve_scaled,
    toppra_classes,
    trim_ends,
    vector_norm,
)

__all__ = ["RetimeResult", "retime_path", "retime_waypoints", "run_toppra_path", "run_toppra_waypoints"]


@dataclass(frozen=True)
class RetimeResult:
    """Result of a toppra retiming (all times in s, limits in the units of the path).

    Attributes
    ----------
    duration : float
        Time-optimal duration found by toppra; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a toppra return code (``"FailUncontrollable"``, ``"ErrForwardPassFail"``, ...),
        ``"LimitViolation"`` (sampled |v| or |a| above ``LIMIT_FACTOR`` times the limit: a
        velocity jump in the path not given as a kink) or ``"error: <message>"``.
    gridpoints : int
        toppra gridpoints used (after retries, summed over pieces).
    solve_time : float
        Wall time of the whole call.
    peak_velocity, peak_acceleration : float
        Largest |q'|, |q''| of the motion, sampled 8 times per grid segment and at every path
        knot and knot midpoint.
    peak_jerk : float
        Largest |q'''| inside grid segments. toppra's path acceleration is constant per segment,
        so the joint acceleration jumps at every gridpoint (a Dirac jerk, unbounded); those
        jumps are ``accel_jump``, not part of ``peak_jerk``.
    accel_jump : float
        Largest jump of the joint acceleration at a gridpoint.
    toppra_duration : float
        The motion's duration whatever the status (nan if toppra failed).
    optimum : float
        Exact 1-DOF optimum of the same samples (:mod:`pipeline.baselines.optimum`).
    """

    duration: float
    status: str
    gridpoints: int
    solve_time: float
    peak_velocity: float = np.nan
    peak_acceleration: float = np.nan
    peak_jerk: float = np.nan
    accel_jump: float = np.nan
    toppra_duration: float = np.nan
    optimum: float = np.nan
    _motion: Motion | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk of the motion: shape ``(order + 1, len(t))``.

        At rest at its end points outside ``[0, toppra_duration]`` (at 0 and at the end the
        one-sided limits); all nan if toppra failed. The jerk is the part inside grid segments
        (see ``peak_jerk``). This is toppra's ``ParametrizeConstAccel`` motion (constant path
        acceleration between gridpoints) evaluated vectorized, plus the trimmed end stretches.
        """
        return evaluate_motion(self._motion, t, order, 1)[:, 0]

    def via_time(self, q_via: float) -> float:
        """First time at which the motion is at position ``q_via``; nan if never (or failed)."""
        if self._motion is None:
            return np.nan
        return float(self._motion.via_time(float(q_via)))


def _failure(status, n, t0, optimum=np.nan):
    return RetimeResult(np.nan, status, int(n), time.perf_counter() - t0, optimum=optimum)


def _rest_phase(dist, speed, a, at_start):
    """Joint-space phase between rest and ``speed`` over ``dist`` (signed), as quadratic pieces.

    Returns a list of (dt, q_offset, v_start, acc) in physical units, q_offset from the rest
    point (start) or from the path point (end). Constant acceleration ``speed**2 / (2|dist|)``
    (<= a by construction) if ``speed > 0``, else a rest-to-rest triangle.
    """
    if dist == 0:
        return []
    sgn = np.sign(dist)
    d = abs(dist)
    if speed > 0:
        dt = 2.0 * d / speed
        acc = speed / dt
        return [(dt, 0.0, 0.0, sgn * acc)] if at_start else [(dt, 0.0, sgn * speed, -sgn * acc)]
    h = np.sqrt(d / a)
    return [(h, 0.0, 0.0, sgn * a), (h, sgn * d / 2, sgn * a * h, -sgn * a)]


def _retime(pieces_q, s_all, q_all, dq_all, v_max, a_max, gridpoints, t0, trimmed=(0.0, 0.0)):
    """Scale, solve (with retries) and pack. ``pieces_q``: PPoly q(s) per piece, physical.

    ``s_all, q_all, dq_all`` are the untrimmed samples: they give the exact optimum (the time
    unit) and the range of q. ``trimmed``: signed distances of the trimmed end stretches (from
    the first sample to the first piece; from the last piece to the last sample).
    """
    n_req = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    v, a = float(v_max), float(a_max)
    if not (v > 0 and a > 0):
        return _failure(f"error: limits must be > 0 (v_max = {v_max}, a_max = {a_max})", 0, t0)
    if n_req < 2:
        return _failure(f"error: gridpoints = {gridpoints}: need >= 2", 0, t0)
    scale_q = float(np.ptp(q_all))
    q_ref = float(q_all[0])
    tau = float(optimal_duration(breakpoints(q_all, dq_all, s_all), v, a)) if scale_q > 0 else 0.0
    if scale_q == 0 or tau == 0:
        motion = rest_motion(np.array([q_ref]))
        return RetimeResult(0.0, "ok", 0, time.perf_counter() - t0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                            motion)
    pps = scaled_pieces(pieces_q, q_ref, scale_q)
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    dist0, dist1 = (float(d) / scale_q for d in trimmed)  # trimmed stretches, dimensionless
    # the joint leaves/enters a trimmed stretch at most at the bang-bang speed sqrt(2 a d)
    w_start = w_end = None
    if dist0 != 0 and np.sign(pps[0](0.0, 1)[0]) == np.sign(dist0):
        w_start = min(np.sqrt(2.0 * at * abs(dist0)), vt)
    if dist1 != 0 and np.sign(pps[-1](1.0, 1)[0]) == np.sign(dist1):
        w_end = min(np.sqrt(2.0 * at * abs(dist1)), vt)

    opt = tau
    status, n_used, pieces = solve_scaled(pps, np.array([vt]), np.array([at]), n_req, w_start, w_end)
    if status != "ok":
        return _failure(status, n_used, t0, opt)
    arr, t_acc = motion_segments(pieces)
    if arr is None:
        return _failure("error: zero path speed on a segment", n_used, t0, opt)

    # trimmed end stretches: joint-space quadratic phases matching toppra's end speeds
    speed0 = vector_norm(pieces[0].d_start) * pieces[0].sd[0] * scale_q / tau
    speed1 = vector_norm(pieces[-1].d_end) * pieces[-1].sd[-1] * scale_q / tau
    pre, t_pre = [], 0.0
    for dt, dq0, v0, acc in _rest_phase(dist0 * scale_q, speed0, a, True):
        pre.append((t_pre, dt, q_ref + dq0, v0, acc))
        t_pre += dt
    q_path_end = float(q_all[-1]) - float(trimmed[1])
    post, t_post = [], t_pre + t_acc * tau
    for dt, dq0, v0, acc in _rest_phase(dist1 * scale_q, speed1, a, False):
        post.append((t_post, dt, q_path_end + dq0, v0, acc))
        t_post += dt
    motion = core_motion(arr, t_acc, pps, np.array([q_ref]), np.array([scale_q]), tau, pre, post,
                          np.array([q_ref]), np.array([float(q_all[-1])]))
    peak_v, peak_a, peak_j, jump = (float(x[0]) for x in motion_peaks(motion))
    T = motion.duration
    status = "LimitViolation" if peak_v > LIMIT_FACTOR * v or peak_a > LIMIT_FACTOR * a else "ok"
    return RetimeResult(T if status == "ok" else np.nan, status, n_used,
                        time.perf_counter() - t0, peak_v, peak_a, peak_j, jump, T, opt, motion)


def retime_path(s, q, dq_ds, v_max, a_max, gridpoints=None) -> RetimeResult:
    """Time-optimal retiming of a sampled 1-DOF path q(s) under |v| <= v_max, |a| <= a_max.

    The path is the cubic Hermite interpolant of the samples with their exact derivative; on
    coarse samples it was more accurate than toppra's ``SplineInterpolator`` (31 samples of
    Williams' polynomial: +0.13 % vs +0.74 % at 1000 gridpoints; equal from ~400 samples). The
    joint starts and ends at rest. A velocity jump (kink) is given as two samples with the same
    ``s`` (left, then right limit of dq/ds); see :mod:`pipeline.baselines.toppra_setup`.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (any range; repeated only at kinks).
    q, dq_ds : array_like, shape (m,)
        Positions and exact path derivative dq/ds at ``s``.
    v_max, a_max : float
        Positive limits.
    gridpoints : int, optional
        toppra gridpoints (default ``DEFAULT_GRIDPOINTS``).

    Returns
    -------
    RetimeResult
        Never raises: bad input and toppra failures are statuses.
    """
    toppra_classes()  # import toppra (~1 s the first time) outside the timed part
    t0 = time.perf_counter()
    try:
        s = np.asarray(s, dtype=float)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq_ds, dtype=float)
        if s.ndim != 1 or s.shape != q.shape or s.shape != dq.shape or s.size < 2:
            raise ValueError(f"s, q, dq_ds must be 1-D of one length >= 2 "
                             f"(got shapes {s.shape}, {q.shape}, {dq.shape})")
        cuts = kink_cuts(s, q[None], dq[None], "q")
        scale = float(np.ptp(q))
        i0, i1 = trim_ends(q, cuts, TRIM_RTOL * scale) if scale > 0 else (0, s.size - 1)
        bounds = np.concatenate([[i0], cuts[(cuts > i0) & (cuts <= i1)], [i1 + 1]])
        pieces = [CubicHermiteSpline(s[i:j], q[i:j], dq[i:j])
                  for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
    except ValueError as e:
        return _failure(f"error: {e}", 0, t0)
    return _retime(pieces, s, q, dq, v_max, a_max, gridpoints, t0,
                   (q[i0] - q[0], q[-1] - q[i1]))


def retime_waypoints(times, positions, v_max, a_max, gridpoints=None) -> RetimeResult:
    """Time-optimal retiming of the clamped cubic spline through the waypoints.

    The path is ``CubicSpline(times, positions, bc_type="clamped")`` (zero end slopes: rest
    ends) with s = time normalized to [0, 1], retimed like :func:`retime_path` (no resampling:
    toppra gets the spline itself). The waypoint times only shape the path; the via point is
    passed whenever that is optimal (``RetimeResult.via_time``).

    Parameters
    ----------
    times : array_like, shape (k,)
        Strictly increasing waypoint times, e.g. ``(0, t_v, t_s)``.
    positions : array_like, shape (k,)
        Waypoint positions, e.g. ``(q0, via, final)``.
    v_max, a_max : float
        Positive limits.
    gridpoints : int, optional
        toppra gridpoints (default ``DEFAULT_GRIDPOINTS``).

    Returns
    -------
    RetimeResult
    """
    toppra_classes()
    t0 = time.perf_counter()
    try:
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if times.ndim != 1 or times.shape != positions.shape or times.size < 2:
            raise ValueError("times and positions must be 1-D of one length >= 2")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError("times and positions must be finite")
        if np.any(np.diff(times) <= 0):
            raise ValueError("times must be strictly increasing")
        sw = (times - times[0]) / (times[-1] - times[0])
        cs = CubicSpline(sw, positions, bc_type="clamped")
    except ValueError as e:
        return _failure(f"error: {e}", 0, t0)
    ss = np.union1d(np.linspace(0.0, 1.0, 2001), sw)  # for the exact optimum (time unit) only
    qs = cs(ss)
    qs[0], qs[-1] = positions[0], positions[-1]
    return _retime([cs], ss, qs, cs(ss, 1), v_max, a_max, gridpoints, t0)



def _baseline(res: RetimeResult, via: float) -> BaselineResult:
    """A retiming as a baseline result; extras ``gridpoints`` and ``solve_time`` if ok."""
    if not res.ok:
        return BaselineResult(status=str(res.status), solve_time=res.solve_time)
    return BaselineResult(res.duration, "ok", res.solve_time,
                          res.via_time(via) if np.isfinite(via) else np.nan,
                          {"gridpoints": res.gridpoints, "solve_time": res.solve_time},
                          profile=res.evaluate)


def run_toppra_path(case: BaselineCase) -> BaselineResult:
    """The ``toppra_path`` baseline: the homotopy's own path, retimed."""
    return _baseline(retime_path(*case.path, case.v_max, case.a_max), case.via)


def run_toppra_waypoints(case: BaselineCase) -> BaselineResult:
    """The ``toppra_waypoints`` baseline: the clamped spline through the waypoints, retimed."""
    times = [0.0, case.t_v, case.t_s] if case.has_via else [0.0, case.t_s]
    pos = [case.q0, case.via, case.final] if case.has_via else [case.q0, case.final]
    return _baseline(retime_waypoints(times, pos, case.v_max, case.a_max), case.via)
