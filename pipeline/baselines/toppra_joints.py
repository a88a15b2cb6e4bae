"""Time-optimal retiming of a multi-DOF path with toppra under per-joint |v|, |a| limits
(:func:`retime_joint_path`) and a lower bound on its optimum (:func:`joint_lower_bound`).

The measures of :mod:`pipeline.baselines.toppra_setup`, per joint (each joint divided by
its range, time in units of :func:`joint_lower_bound`); the trimmed end stretches are one
constant-path-acceleration segment along the exact path, at most ``STRETCH_SEGMENTS`` grid
segments long (see the function). On 7-DOF straight lines (quintic blend, Panda limits):
+0.31 % to +0.40 % over the exact optimum at 1000 gridpoints, |a| at most 0.04 % over its limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from .optimum import path_optimal_duration
from .result import TRUSTED
from .toppra_motion import Motion, core_motion, evaluate_motion, motion_peaks, motion_segments, rest_motion
from .toppra_setup import (
    DEFAULT_GRIDPOINTS,
    LIMIT_FACTOR,
    STRETCH_SEGMENTS,
    TRIM_RTOL,
    X_CAP,
    path_samples,
    scaled_pieces,
    solve_scaled,
    toppra_classes,
    trim_ends,
)

__all__ = ["CERT_RTOL", "JOINT_BUDGET", "JointRetimeResult", "Stretch", "cut_piece", "joint_failure",
           "certify_by_doubling", "joint_lower_bound", "joint_result", "retime_joint_path", "stretch_speed"]

CERT_RTOL = 0.005
"""The stated tolerance on the estimated excess over the optimum (as for 1-DOF toppra)."""

JOINT_BUDGET = 8000
"""Gridpoints all solves of one multi-DOF retiming may spend."""


@dataclass(frozen=True)
class JointRetimeResult:
    """Result of a multi-DOF toppra retiming (times in s, limits in the units of the path).

    Attributes
    ----------
    duration : float
        Time-optimal duration found by toppra; nan unless :attr:`ok`.
    status : str
        ``"ok"``, ``"refined"``, ``"inaccurate (+x.x %)"`` (see :func:`retime_joint_path`), a
        toppra return code (``"FailUncontrollable"``, ...), ``"LimitViolation"``
        (some joint's sampled |v| or |a| above ``LIMIT_FACTOR`` times its limit) or
        ``"error: <message>"``.
    gridpoints : int
        toppra gridpoints used (after retries, summed over pieces).
    solve_time : float
        Wall time of the whole call.
    lower_bound : float
        :func:`joint_lower_bound` of the same samples (also toppra's time unit).
    peak_velocity, peak_acceleration, peak_jerk, accel_jump : numpy.ndarray, shape (dof,)
        Per joint, sampled like the peaks of
        :class:`~pipeline.baselines.toppra_path.RetimeResult` (all nan on failure).
    toppra_duration : float
        The motion's duration whatever the status (nan if toppra failed).
    error_estimate : float
        Estimated relative excess of the duration over the optimum (see
        :func:`retime_joint_path`); nan for a single solve or a failure.
    """

    duration: float
    status: str
    gridpoints: int
    solve_time: float
    lower_bound: float = np.nan
    peak_velocity: np.ndarray | None = None
    peak_acceleration: np.ndarray | None = None
    peak_jerk: np.ndarray | None = None
    accel_jump: np.ndarray | None = None
    toppra_duration: float = np.nan
    dof: int = 0
    _motion: Motion | None = field(default=None, repr=False, compare=False)
    error_estimate: float = np.nan

    @property
    def ok(self) -> bool:
        """A trusted duration: ``"ok"`` or ``"refined"`` (:data:`~pipeline.baselines.result.TRUSTED`)."""
        return self.status in TRUSTED

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk: shape ``(order + 1, dof, len(t))``.

        As :meth:`pipeline.baselines.toppra_path.RetimeResult.evaluate`: at rest at the end points
        outside ``[0, toppra_duration]``, all nan if toppra failed. The jerk is the smooth part
        inside grid segments: ``ParametrizeConstAccel`` keeps the path acceleration constant between
        gridpoints, so the joint accelerations jump there (``accel_jump``; Dirac jerks, left
        out).
        """
        return evaluate_motion(self._motion, t, order, self.dof)

    def time_at(self, s) -> np.ndarray:
        """Times at which the motion reaches the path parameters ``s`` (nan if it failed).

        At a kink (repeated s) the time is the same for both sides.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self._motion is None:
            return np.full(s.size, np.nan)
        if self.toppra_duration == 0:
            return np.zeros(s.size)
        return self._motion.time_at(s)


def joint_failure(status, n, t0, dof, lower=np.nan):
    nan = np.full(dof, np.nan)
    return JointRetimeResult(np.nan, status, int(n), time.perf_counter() - t0, lower, nan, nan, nan,
                             nan, dof=dof)


def _joint_samples(s, Q, dQ_ds, v_max=None, a_max=None):
    """Arrays ``s (m,), Q, dQ (dof, m), v, a (dof,)`` and the kink cuts; ValueError if bad."""
    s = np.asarray(s, dtype=float)
    Q = np.asarray(Q, dtype=float)
    dQ = np.asarray(dQ_ds, dtype=float)
    if s.ndim != 1 or s.size < 2 or Q.ndim != 2 or Q.shape != (Q.shape[0], s.size) \
            or dQ.shape != Q.shape or Q.shape[0] < 1:
        raise ValueError(f"s must be (m,) with m >= 2 and Q, dQ_ds (dof, m) "
                         f"(got shapes {s.shape}, {Q.shape}, {dQ.shape})")
    s, Q, dQ, cuts = path_samples(s, Q, dQ, "Q")
    lim = []
    for name, x in (("v_max", v_max), ("a_max", a_max)):
        x = np.asarray(x, dtype=float)
        if x.shape != (Q.shape[0],) or not np.all(np.isfinite(x) & (x > 0)):
            raise ValueError(f"{name} must be {Q.shape[0]} finite numbers > 0 (got {x.tolist()})")
        lim.append(x)
    return s, Q, dQ, lim[0], lim[1], cuts


@dataclass
class Stretch:
    """A trimmed end stretch solved outside toppra: one segment of constant path acceleration
    between rest and toppra's path speed (read by :func:`motion_segments` like a solved _Piece)."""

    ss: np.ndarray
    sd: np.ndarray


def cut_piece(pp, x):
    """The PPoly ``pp`` split at ``x`` (inside its range): the parts on either side."""
    i = int(np.clip(np.searchsorted(pp.x, x, side="right") - 1, 0, pp.x.size - 2))
    if x == pp.x[i]:
        return PPoly(pp.c[:, :i], pp.x[: i + 1]), PPoly(pp.c[:, i:], pp.x[i:])
    k = pp.c.shape[0] - 1
    taylor = np.stack([pp(x, k - m) / math.factorial(k - m) for m in range(k + 1)])
    return (PPoly(pp.c[:, : i + 1], np.append(pp.x[: i + 1], x)),
            PPoly(np.concatenate([taylor[:, None], pp.c[:, i + 1:]], axis=1),
                  np.concatenate([[x], pp.x[i + 1:]])))


def stretch_speed(pp, vt, at, start):
    """Largest path speed at the inner end of a trimmed stretch ``pp`` (dimensionless).

    On the stretch sd^2 is linear in s, from 0 at the outer end (start of the path if ``start``)
    to x at the inner end: the joints' accelerations ``q~'' sd^2 + q~' u`` and velocities are x
    times functions of s, bounded on 65 samples.
    """
    s0, s1 = float(pp.x[0]), float(pp.x[-1])
    h = s1 - s0
    ss = np.linspace(s0, s1, 65)
    w = ((ss - s0) if start else (s1 - ss))[:, None] / h  # sd^2 / x
    d1, d2 = pp(ss, 1), pp(ss, 2)
    acc = d2 * w + d1 * ((0.5 if start else -0.5) / h)  # joint acceleration / x
    with np.errstate(divide="ignore", over="ignore"):  # -> inf, capped by X_CAP
        x = min(float(np.min(at / np.abs(acc))), float(np.min(vt * vt / (d1 * d1 * w))), X_CAP)
    return float(np.sqrt(x))


def joint_lower_bound(s, Q, dQ_ds, v_max, a_max) -> float:
    """A lower bound on the multi-DOF time-optimal duration along a path.

    The largest over joints of the exact 1-DOF optimum of that joint alone along the same path
    (:func:`pipeline.baselines.optimum.path_optimal_duration`): every joint must make its own
    motion within the limits, whatever the others do. Equal to the multi-DOF optimum when one
    joint moves.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (repeated only at kinks).
    Q, dQ_ds : array_like, shape (dof, m)
        Joint positions and exact path derivatives at ``s``.
    v_max, a_max : array_like, shape (dof,)
        Positive per-joint limits.

    Returns
    -------
    float
        0 for a path on which no joint moves.

    Raises
    ------
    ValueError
        On bad shapes, non-finite samples or limits that are not > 0.
    """
    s, Q, dQ, v, a, _ = _joint_samples(s, Q, dQ_ds, v_max, a_max)
    return max(path_optimal_duration(Q[j], v[j], a[j], dq_ds=dQ[j], s=s) for j in range(Q.shape[0]))


def retime_joint_path(s, Q, dQ_ds, v_max, a_max, gridpoints=None, *, rtol=CERT_RTOL,
                      budget=JOINT_BUDGET) -> JointRetimeResult:
    """Time-optimal retiming of a sampled multi-DOF path Q(s) under per-joint |v|, |a| limits.

    toppra (TOPPRA, ``JointVelocityConstraint`` and ``JointAccelerationConstraint``,
    ``ParametrizeConstAccel``) on the cubic Hermite interpolant of the samples with their exact
    derivatives, with the measures of the 1-DOF :func:`~pipeline.baselines.toppra_path.retime_path`
    (:mod:`pipeline.baselines.toppra_setup`; dimensionless: each joint divided by its range,
    time in units of :func:`joint_lower_bound`; sd^2 cap; free sd at rest ends; split at kinks,
    retries). End stretches where every joint stays within ``TRIM_RTOL``
    of its range from its end position are one segment of constant path acceleration from rest
    along the exact path, outside toppra; toppra's speed there is bounded so that the segment
    keeps the limits (without this, braking into a flat rest end, q - q_end ~ (s - 1)^3, broke
    |a| <= a_max by 2 % inside toppra's segments at any gridpoint count). A kink (two samples
    with the same ``s``) is passed without stopping only if the two slopes point the same way
    (then the joint velocities stay continuous); otherwise the robot stops there. Joints that do
    not move are allowed. The robot starts and ends at rest.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (any range; repeated only at kinks).
    Q, dQ_ds : array_like, shape (dof, m)
        Joint positions and exact path derivatives dQ/ds at ``s``.
    v_max, a_max : array_like, shape (dof,)
        Positive per-joint limits.
    gridpoints : int, optional
        toppra gridpoints of the result (default ``DEFAULT_GRIDPOINTS``); it is checked against
        a solve at half as many (``error_estimate``) and doubled while that estimate is above
        ``rtol`` and ``budget`` gridpoints (all solves) allow.
    rtol, budget : float, int
        The tolerance on the estimated excess and the gridpoints all solves may spend.

    There is no exact optimum here: the error estimate is toppra's convergence, ``|T(N/2) /
    T(N) - 1|`` (its error is first order in 1/N, so that is about the excess of T(N)), or
    ``T(N) / joint_lower_bound - 1`` where that is smaller (a bound: the lower bound is one).
    The convergence estimate is not a bound: on Williams' polynomial (one joint, N = 1000) it
    said 0.11 % where the true excess is 0.35 % (toppra's error is not monotone in N).
    Status ``"ok"`` (the first estimate within ``rtol``), ``"refined"``, ``"inaccurate (+x.x
    %)"`` or why toppra failed.

    Returns
    -------
    JointRetimeResult
        Never raises: bad input and toppra failures are statuses.
    """
    n = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    t0 = time.perf_counter()
    coarse = _joint_once(s, Q, dQ_ds, v_max, a_max, max(2, n // 2))
    if coarse.status.startswith("error") or coarse.toppra_duration == 0:
        return coarse
    return certify_by_doubling(lambda k: _joint_once(s, Q, dQ_ds, v_max, a_max, k), coarse, n,
                               rtol, budget, t0)


def certify_by_doubling(once, coarse: JointRetimeResult, n: int, rtol: float, budget: int,
                        t0: float) -> JointRetimeResult:
    """The solve ``once(n)`` checked against ``coarse`` (at ``n / 2``), ``n`` doubled while the
    estimate ``|T(n/2) / T(n) - 1|`` (or ``T(n) / lower bound - 1``, if smaller) is above
    ``rtol`` and ``budget`` gridpoints allow: status ``ok`` / ``refined`` / ``inaccurate``."""
    spent, passes = coarse.gridpoints, 1
    while True:
        fine = once(n)
        spent, passes = spent + fine.gridpoints, passes + 1
        if not fine.ok:
            return replace(fine, solve_time=time.perf_counter() - t0)
        est = abs(coarse.duration / fine.duration - 1.0) if coarse.ok else np.inf
        est = min(est, fine.duration / fine.lower_bound - 1.0)
        if est <= rtol or spent + 2 * n > budget:
            break
        coarse, n = fine, 2 * n
    status = "ok" if est <= rtol and passes == 2 else "refined" if est <= rtol \
        else f"inaccurate (+{100 * est:.1f} %)"
    return replace(fine, duration=fine.duration if est <= rtol else np.nan, status=status,
                   error_estimate=float(est), solve_time=time.perf_counter() - t0)


def _joint_once(s, Q, dQ_ds, v_max, a_max, gridpoints) -> JointRetimeResult:
    """One toppra solve of :func:`retime_joint_path` at ``gridpoints`` uniform gridpoints."""
    toppra_classes()
    t0 = time.perf_counter()
    dof = int(np.shape(Q)[0]) if np.ndim(Q) == 2 else 0
    n_req = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    try:
        s, Q, dQ, v, a, cuts = _joint_samples(s, Q, dQ_ds, v_max, a_max)
        if n_req < 2:
            raise ValueError(f"gridpoints = {gridpoints}: need >= 2")
        tau = joint_lower_bound(s, Q, dQ, v, a)
        bounds = np.concatenate([[0], cuts, [s.size]])
        pieces_q = [CubicHermiteSpline(s[i:j], Q[:, i:j].T, dQ[:, i:j].T)
                    for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
        # trimmed stretches, at most STRETCH_SEGMENTS grid segments long (first-order time error)
        i0, i1 = trim_ends(Q, cuts, TRIM_RTOL * np.ptp(Q, axis=1))
        ds_max = STRETCH_SEGMENTS * (s[-1] - s[0]) / n_req
        s_a, s_b = min(s[i0], s[0] + ds_max), max(s[i1], s[-1] - ds_max)
        pre, post = [], []
        if s[0] < s_a < min(s_b, pieces_q[0].x[-1]):
            pre, pieces_q[0] = cut_piece(pieces_q[0], s_a)
        if max(s_a, pieces_q[-1].x[0]) < s_b < s[-1]:
            pieces_q[-1], post = cut_piece(pieces_q[-1], s_b)
        pre, post = [pre] if pre else [], [post] if post else []
    except ValueError as e:
        return joint_failure(f"error: {e}", 0, t0, dof)
    if tau == 0:
        zero = np.zeros(dof)
        return JointRetimeResult(0.0, "ok", 0, time.perf_counter() - t0, 0.0, zero, zero, zero,
                                 zero, 0.0, dof, rest_motion(Q[:, 0].copy()))
    q_ref = Q[:, 0].copy()
    scale_q = np.ptp(Q, axis=1)
    scale_q = np.where(scale_q > 0, scale_q, 1.0)
    pps = scaled_pieces(pre + pieces_q + post, q_ref, scale_q)
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    sd_start = stretch_speed(pps[0], vt, at, True) if pre else None
    sd_end = stretch_speed(pps[-1], vt, at, False) if post else None
    status, n_used, pieces = solve_scaled(pps[len(pre): len(pps) - len(post)], vt, at, n_req,
                                    sd_start=sd_start, sd_end=sd_end)
    if status != "ok":
        return joint_failure(status, n_used, t0, dof, tau)
    return joint_result(pieces, pps, bool(pre), bool(post), q_ref, scale_q, tau, Q, s, v, a,
                        n_used, t0, dof)


def joint_result(pieces, pps, pre: bool, post: bool, q_ref, scale_q, tau, Q, s, v, a, n_used, t0,
                 dof) -> JointRetimeResult:
    """The retimed motion from toppra's solved ``pieces`` of the scaled path ``pps`` (the trimmed
    end stretches ``pre``/``post`` added as segments from and to rest), checked against the
    limits ``v``, ``a`` (status ``LimitViolation`` beyond :data:`LIMIT_FACTOR`)."""
    if pre:
        pieces.insert(0, Stretch(pps[0].x[[0, -1]], np.array([0.0, pieces[0].sd[0]])))
    if post:
        pieces.append(Stretch(pps[-1].x[[0, -1]], np.array([pieces[-1].sd[-1], 0.0])))
    arr, t_acc = motion_segments(pieces)
    if arr is None:
        return joint_failure("error: zero path speed on a segment", n_used, t0, dof, tau)
    motion = core_motion(arr, t_acc, pps, q_ref, scale_q, tau, q_first=q_ref,
                         q_last=Q[:, -1].copy(), s_range=(s[0], s[-1]))
    peak_v, peak_a, peak_j, jump = motion_peaks(motion)
    T = motion.duration
    bad = np.any(peak_v > LIMIT_FACTOR * v) or np.any(peak_a > LIMIT_FACTOR * a)
    status = "LimitViolation" if bad else "ok"
    return JointRetimeResult(T if status == "ok" else np.nan, status, n_used,
                             time.perf_counter() - t0, tau, peak_v, peak_a, peak_j, jump, T, dof,
                             motion)
