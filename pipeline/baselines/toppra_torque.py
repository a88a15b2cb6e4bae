"""Torque-limited time-optimal retiming of a multi-DOF path: toppra with the arm's joint torques.

toppra's ``JointTorqueConstraint`` with Pinocchio's RNEA as its inverse dynamics, next to the
per-joint |v|, |a| limits, on the cubic Hermite interpolant of the same joint-space path as the
kinematic retiming (:func:`pipeline.baselines.toppra_joints.retime_joint_path`), made
dimensionless the same way (:mod:`pipeline.baselines.toppra_setup`: each joint divided by its
range, time in units of the kinematic lower bound, sd^2 capped). The torque rows are, for
``q(s)`` and path speed sd: ``tau = M(q) q' sdd + (M(q) q'' + q'^T C q') sd^2 + g(q)``, within
+-tau_max; toppra evaluates them at its gridpoints (collocation), so between gridpoints the
torque may pass its limit by a little (:data:`TORQUE_RTOL` states how much is allowed).

Simpler than the kinematic retiming, on purpose: sd = 0 at both ends (no free rest ends, no
trimmed end stretches) and at a kink whose two slopes differ (the robot stops there); a kink whose
slopes agree (a C1 via point sampled twice) is one sample. With the torque rows left out it is a
kinematic retiming on the same grid (``arm=None``): the torque-limited duration is never below
that one, the same discrete problem with more constraints.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .toppra_joints import (
    CERT_RTOL,
    JOINT_BUDGET,
    JointRetimeResult,
    Stretch,
    certify_by_doubling,
    cut_piece,
    joint_failure,
    joint_lower_bound,
    joint_result,
    stretch_speed,
)
from .toppra_setup import (
    DEFAULT_GRIDPOINTS,
    RETRY_FACTORS,
    STRETCH_SEGMENTS,
    TRIM_RTOL,
    X_CAP,
    path_samples,
    scaled_pieces,
    toppra_classes,
    trim_ends,
)

__all__ = ["retime_torque_path", "TORQUE_RTOL", "SAME_SLOPE_RTOL"]

TORQUE_RTOL = 0.02
"""Allowed excess of |tau| over tau_max between gridpoints, relative to tau_max (the stated
tolerance of the tests, measured on dense samples)."""

SAME_SLOPE_RTOL = 1e-9
"""A kink whose left and right slopes differ by at most this times max |dq/ds| is no kink."""


def _merge_smooth_kinks(s, Q, dQ):
    """Drop the second sample of every repeated s whose two slopes agree (see the module)."""
    same = np.flatnonzero(np.diff(s) == 0)
    tol = SAME_SLOPE_RTOL * np.max(np.abs(dQ), axis=1, keepdims=True)
    smooth = same[np.all(np.abs(dQ[:, same + 1] - dQ[:, same]) <= tol, axis=0)]
    keep = np.ones(s.size, bool)
    keep[smooth + 1] = False
    return s[keep], Q[:, keep], dQ[:, keep]


def _end_speed(pp, vt, at, start, inv_dyn, tau_max):
    """Largest path speed at the inner end of a trimmed end stretch (dimensionless), as the
    kinematic retiming's, and within the torque limits: on the stretch sd^2 = x w(s) is linear
    from 0 at the outer end, the accelerations are x times ``acc(s)``, the torques ``g(q) + x
    M(q) acc(s)`` (velocity terms x times too, bounded on 65 samples)."""
    x = stretch_speed(pp, vt, at, start) ** 2
    if inv_dyn is None:
        return float(np.sqrt(x))
    s0, s1 = float(pp.x[0]), float(pp.x[-1])
    h = s1 - s0
    ss = np.linspace(s0, s1, 65)
    w = ((ss - s0) if start else (s1 - ss)) / h
    d1, d2 = pp(ss, 1), pp(ss, 2)
    acc = d2 * w[:, None] + d1 * ((0.5 if start else -0.5) / h)
    for k in range(ss.size):  # tau(x) = g + x (tau(v = sqrt(w) d1, a = acc) - g) per sample
        g = inv_dyn(pp(ss[k]), np.zeros(vt.size), np.zeros(vt.size))
        per_x = inv_dyn(pp(ss[k]), np.sqrt(w[k]) * d1[k], acc[k]) - g
        room = np.where(per_x > 0, tau_max - g, -tau_max - g)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(per_x != 0, room / per_x, np.inf)
        x = min(x, float(np.min(np.maximum(bound, 0.0))))
    return float(np.sqrt(x))


def _inverse_dynamics(arm, q_ref, scale_q, tau):
    """RNEA in the dimensionless coordinates: q = q_ref + scale q~, time t = tau t~."""
    import pinocchio as pin  # lazy: a heavy optional library

    model, data = arm.model, arm.data
    k1, k2 = scale_q / tau, scale_q / (tau * tau)

    def inv_dyn(q, v, a):
        return pin.rnea(model, data, q_ref + scale_q * np.asarray(q), k1 * np.asarray(v),
                        k2 * np.asarray(a))

    return inv_dyn


def _once(s, Q, dQ_ds, v_max, a_max, arm, tau_max, gridpoints) -> JointRetimeResult:
    """One solve at ``gridpoints`` (split over the pieces by length), retried on failure."""
    t0 = time.perf_counter()
    dof = int(np.shape(Q)[0]) if np.ndim(Q) == 2 else 0
    try:
        s, Q, dQ = (np.asarray(x, dtype=float) for x in (s, Q, dQ_ds))
        if Q.ndim != 2 or Q.shape != dQ.shape or s.shape != Q.shape[1:]:
            raise ValueError(f"s must be (m,) and Q, dQ_ds (dof, m) (got shapes {s.shape}, "
                             f"{Q.shape}, {dQ.shape})")
        v, a = (np.asarray(x, dtype=float) for x in (v_max, a_max))
        s, Q, dQ = _merge_smooth_kinks(*path_samples(s, Q, dQ, "Q")[:3])
        s, Q, dQ, cuts = path_samples(s, Q, dQ, "Q")
        tau = joint_lower_bound(s, Q, dQ, v, a)
        if arm is not None and (np.shape(tau_max) != (dof,) or arm.dof != dof):
            raise ValueError(f"tau_max and the arm need {dof} joints")
    except ValueError as e:
        return joint_failure(f"error: {e}", 0, t0, dof)
    if tau == 0:
        return joint_failure("error: the path does not move", 0, t0, dof, 0.0)
    bounds = np.concatenate([[0], cuts, [s.size]])
    pieces_q = [CubicHermiteSpline(s[i:j], Q[:, i:j].T, dQ[:, i:j].T)
                for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
    # flat end stretches: one segment of constant path acceleration outside toppra, as in the
    # kinematic retiming (its speed bounded by the joint limits and, here, the torques)
    i0, i1 = trim_ends(Q, cuts, TRIM_RTOL * np.ptp(Q, axis=1))
    ds_max = STRETCH_SEGMENTS * (s[-1] - s[0]) / gridpoints
    s_a, s_b = min(s[i0], s[0] + ds_max), max(s[i1], s[-1] - ds_max)
    pre = post = None
    if s[0] < s_a < min(s_b, pieces_q[0].x[-1]):
        pre, pieces_q[0] = cut_piece(pieces_q[0], s_a)
    if max(s_a, pieces_q[-1].x[0]) < s_b < s[-1]:
        pieces_q[-1], post = cut_piece(pieces_q[-1], s_b)
    q_ref = Q[:, 0].copy()
    scale_q = np.ptp(Q, axis=1)
    scale_q = np.where(scale_q > 0, scale_q, 1.0)
    pps = scaled_pieces(([pre] if pre else []) + pieces_q + ([post] if post else []), q_ref, scale_q)
    inner = pps[int(pre is not None): len(pps) - int(post is not None)]
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    inv_dyn = None if arm is None else _inverse_dynamics(arm, q_ref, scale_q, tau)
    lim = None if arm is None else np.asarray(tau_max, dtype=float)
    sd_start = _end_speed(pps[0], vt, at, True, inv_dyn, lim) if pre else 0.0
    sd_end = _end_speed(pps[-1], vt, at, False, inv_dyn, lim) if post else 0.0
    import toppra  # lazy: toppra imports matplotlib

    PPolyPath, CappedVelocity, TOPPRA = toppra_classes()
    constraints = [CappedVelocity(np.stack([-vt, vt], axis=1), X_CAP),
                   toppra.constraint.JointAccelerationConstraint(np.stack([-at, at], axis=1))]
    if arm is not None:
        constraints.append(toppra.constraint.JointTorqueConstraint(
            inv_dyn, np.stack([-lim, lim], axis=1), np.zeros(dof)))
    lengths = np.array([pp.x[-1] - pp.x[0] for pp in inner])
    status, used = "FailUncontrollable", 0
    for f in RETRY_FACTORS:
        solved, used, status = [], 0, "ok"
        for k, pp in enumerate(inner):
            n = max(16, round(gridpoints * f * lengths[k] / lengths.sum()))
            algo = TOPPRA(constraints, PPolyPath(pp), np.linspace(pp.x[0], pp.x[-1], n),
                          "ParametrizeConstAccel")
            algo.end_range = (0.0, sd_end if k == len(inner) - 1 else 0.0)
            used += n
            try:
                with np.errstate(all="ignore"):
                    K = algo.compute_controllable_sets(*algo.end_range)
                    sd0 = min(sd_start, np.sqrt(max(float(K[0, 1]), 0.0))) if k == 0 else 0.0
                    algo.compute_parameterization(sd0, 0.0)
                code = algo.problem_data.return_code.name
            except Exception as e:  # toppra raising is a status too
                code = f"error: {type(e).__name__}: {e}"
            if code != "Ok":
                status = code
                break
            data = algo.problem_data
            solved.append(Stretch(np.asarray(data.gridpoints, float),
                                  np.maximum(np.asarray(data.sd_vec, float), 0.0)))
        if status == "ok":
            break
    if status != "ok":
        return joint_failure(status, used, t0, dof, tau)
    return joint_result(solved, pps, bool(pre), bool(post), q_ref, scale_q, tau, Q, s, v, a, used,
                        t0, dof)


def retime_torque_path(s, Q, dQ_ds, v_max, a_max, arm=None, tau_max=None, gridpoints=None, *,
                       rtol=CERT_RTOL, budget=JOINT_BUDGET) -> JointRetimeResult:
    """Time-optimal retiming of a sampled multi-DOF path under |v|, |a| and |tau| limits.

    Parameters
    ----------
    s, Q, dQ_ds, v_max, a_max :
        As :func:`pipeline.baselines.toppra_joints.retime_joint_path`.
    arm : pipeline.robot.dynamics.Arm or None
        The arm's dynamic model (its joints in the order of ``Q``); None: no torque rows.
    tau_max : array_like, shape (dof,)
        Positive torque limits (N m).
    gridpoints, rtol, budget :
        As the kinematic retiming: the result at ``gridpoints`` (default ``DEFAULT_GRIDPOINTS``)
        is checked against a solve at half as many; while ``|T(N/2) / T(N) - 1|`` is above
        ``rtol`` and the budget allows, N is doubled.

    Returns
    -------
    JointRetimeResult
        Status ``"ok"``, ``"refined"``, ``"inaccurate (+x.x %)"`` (no duration), a toppra return
        code or ``"error: ..."`` (toppra cannot meet the torque limits: ``FailUncontrollable``,
        e.g. gravity alone above a limit somewhere on the path). ``lower_bound`` is the
        kinematic one (a lower bound here too). Never raises.
    """
    n = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    t0 = time.perf_counter()
    coarse = _once(s, Q, dQ_ds, v_max, a_max, arm, tau_max, max(16, n // 2))
    if coarse.status.startswith("error"):
        return coarse
    return certify_by_doubling(lambda k: _once(s, Q, dQ_ds, v_max, a_max, arm, tau_max, k),
                               coarse, n, rtol, budget, t0)
