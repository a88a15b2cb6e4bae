"""Tracking simulation: the arm's forward dynamics under one controller following a trajectory.

A reference trajectory (``q_ref, qdot_ref, qddot_ref`` at the control instants ``t_k = k h``) is
tracked by a **computed-torque** controller sampled at the control rate ``1 / h`` (``rate``,
default :data:`RATE` = 1 kHz, the Panda's control interface; :func:`time_grid`), its torque held
over each control period (zero-order hold):

    qddot_cmd = qddot_ref + Kp e + Kd edot,     e = q_ref - q,
    tau_cmd   = M(q) qddot_cmd + h(q, qdot)     (one RNEA call: rnea(q, qdot, qddot_cmd)),
    tau       = clip(tau_cmd, -tau_max, tau_max),

and the arm is a continuous plant, ``qddot = ABA(q, qdot, tau)`` (Pinocchio's articulated-body
algorithm), integrated over each period under the held torque by classic fourth-order
Runge-Kutta with ``substeps`` sub-steps (default :data:`SUBSTEPS`: converged, halving the
sub-step changes the maximum tracking error of the shipped Panda motions by <= 1e-7 relative,
far below the 1 % asked; tests/robot/test_simulation.py). The error ``e_k = q_ref(t_k) - q(t_k)`` is
measured at the control instants. :func:`track_many` runs a motion's trajectories side by side
(the columns of one batch RNEA and ABA call a stage).

Why computed torque and not PD + feed-forward: the gains ``Kp`` (1/s^2) and ``Kd`` (1/s) act on
the joint accelerations, so each joint's error obeys ``e'' + Kd e' + Kp e = 0`` (exact model, no
saturation, continuous control) whatever its inertia, and the sampled loop's stability
(``Kd h < 2``) does not depend on the link: with this URDF (no rotor inertia) joint 7's inertia
is ~0.007 kg m^2, and torque-unit PD gains such as libfranka's example (Kd = 15 N m s/rad) would
be unstable at 1 kHz (Kd h / I ~ 2.2). The same gains then mean the same closed loop for every
method.

The controller's model is the plant's (no model error, no friction) and the plant is converged:
the tracking error is what the zero-order hold at the control rate and saturation at tau_max
leave (first order in the control period ``h``, see tests/robot/test_simulation.py). Pinocchio is
imported inside the functions, as in :mod:`pipeline.robot.dynamics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dynamics import Arm

__all__ = ["RATE", "SUBSTEPS", "Tracking", "hold", "integrate", "time_grid", "track", "track_many",
           "TRACK_KEYS", "TRACK_JOINT_KEYS"]

#: Control rate (Hz): the control period is the largest <= 1 / RATE that ends on T.
RATE = 1000.0
#: RK4 sub-steps of the plant per control period: halving the sub-step changes
#: the maximum tracking error of the shipped Panda motions by at most 1e-7 relative (measured).
SUBSTEPS = 1
#: Motion-level keys of :attr:`Tracking.motion`.
TRACK_KEYS = ("track_max", "track_rms", "tau_sat_peak")
#: Per-joint keys of :attr:`Tracking.joints`.
TRACK_JOINT_KEYS = ("track_max", "track_rms")


@dataclass(frozen=True)
class Tracking:
    """One simulated tracking run.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        The control instants ``k h``, ``k = 0..n-1``, from 0 to the reference's duration.
    q, error : numpy.ndarray, shape (dof, n)
        Simulated positions and ``q_ref - q`` at the control instants.
    tau : numpy.ndarray, shape (dof, n - 1)
        The applied (saturated) torque held over each control period.
    joints : dict
        ``track_max`` max_k |e_i(t_k)|, ``track_rms`` sqrt(1/T int e_i^2 dt) (trapezoid over the
        control instants), arrays (dof,).
    motion : dict
        ``track_max``, ``track_rms``: the worst joint's; ``tau_sat_peak``: the peak commanded
        torque over its limit, max_i,k |tau_cmd_i| / tau_max_i (above 1: the motors saturated
        and the applied torque was cut to tau_max).
    seconds : float
        Wall time of the run.
    """

    t: np.ndarray
    q: np.ndarray
    error: np.ndarray
    tau: np.ndarray
    joints: dict
    motion: dict
    seconds: float


def time_grid(duration: float, rate: float = RATE) -> np.ndarray:
    """``k h`` for ``k = 0..N``, ``N = ceil(duration * rate)``, ``h = duration / N`` (ends on T)."""
    n = max(1, math.ceil(float(duration) * rate - 1e-9))
    return np.linspace(0.0, float(duration), n + 1)


def _aba(arm: Arm, q, v, tau) -> np.ndarray:
    """``ABA(q, qdot, tau)`` of every column (dof, C): Pinocchio's batch call (one thread), ~5
    us a column plus ~4 us a call."""
    import pinocchio as pin  # lazy, as in pipeline.robot.dynamics

    return np.asarray(pin.abaInParallel(1, arm.pool, q, v, tau)).reshape(q.shape)


def hold(arm: Arm, q, v, tau, h, substeps: int = SUBSTEPS):
    """The plant over one control period under the held torque: ``substeps`` classic RK4 steps of
    ``(q, qdot)' = (qdot, ABA(q, qdot, tau))``; ``q, v, tau`` (dof, C) columns of independent
    runs (one batch ABA a stage serves them all), ``h`` (C,) each run's period (0: it stays).
    Returns ``(q, qdot)`` at the period's end."""
    dt = np.asarray(h, dtype=float) / substeps
    half, sixth = 0.5 * dt, dt / 6.0
    for _ in range(substeps):
        a1 = _aba(arm, q, v, tau)
        v2 = v + half * a1
        a2 = _aba(arm, q + half * v, v2, tau)
        v3 = v + half * a2
        a3 = _aba(arm, q + half * v2, v3, tau)
        v4 = v + dt * a3
        a4 = _aba(arm, q + dt * v3, v4, tau)
        v23, a23 = v2 + v3, a2 + a3  # (sums, not products: small arrays, each op ~1 us)
        q = q + sixth * (v + v23 + v23 + v4)
        v = v + sixth * (a1 + a23 + a23 + a4)
    return q, v


def integrate(arm: Arm, q0, v0, torque: Callable, h: float, steps: int, substeps: int = SUBSTEPS):
    """The arm under a zero-order-held torque: ``tau_k = torque(k, q_k, qdot_k)`` at ``t_k = k h``,
    held over ``[t_k, t_k + h]`` while the plant is integrated by :func:`hold`.

    Returns
    -------
    q, v : numpy.ndarray, shape (dof, steps + 1)
        At the control instants.
    tau : numpy.ndarray, shape (dof, steps)
        The torques applied.
    """
    q = np.empty((steps + 1, arm.dof))
    v = np.empty_like(q)
    tau = np.empty((steps, arm.dof))
    q[0], v[0] = q0, v0
    for k in range(steps):
        tau[k] = torque(k, q[k], v[k])
        qk, vk = hold(arm, q[k][:, None], v[k][:, None], tau[k][:, None], np.array([h]), substeps)
        q[k + 1], v[k + 1] = qk[:, 0], vk[:, 0]
    return q.T, v.T, tau.T


def track(arm: Arm, t, reference, kp, kd, tau_max, *, substeps: int = SUBSTEPS) -> Tracking:
    """Track a reference under the computed-torque controller (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        The control instants (:func:`time_grid`): uniform, starting at 0; the control rate is
        ``1 / (t[1] - t[0])``.
    reference : array_like, shape (3, dof, n)
        ``q_ref, qdot_ref, qddot_ref`` at the control instants; at a jump of qddot_ref, its right
        limit (the acceleration of the period that starts there).
    kp, kd : array_like, shape (dof,)
        Gains (1/s^2, 1/s).
    tau_max : array_like, shape (dof,)
        Torque limits (N m); ``inf``: no saturation.
    substeps : int
        RK4 sub-steps of the plant per control period (:data:`SUBSTEPS`).
    """
    return track_many(arm, [(t, reference)], kp, kd, tau_max, substeps=substeps)[0]


def track_many(arm: Arm, runs, kp, kd, tau_max, *, substeps: int = SUBSTEPS) -> list:
    """:func:`track` of several references at once (``runs``: ``(t, reference)`` pairs, each its
    own grid), side by side as the columns of one batch (one RNEA and one ABA call a stage for
    the runs not yet at their end: ~2-3 times cheaper than one by one on the Panda's five). Each
    run is the one :func:`track` gives alone; ``seconds`` is the batch's wall time."""
    import pinocchio as pin  # lazy, as in pipeline.robot.dynamics

    t0 = time.perf_counter()
    kp, kd, lim = (np.asarray(x, dtype=float)[:, None] for x in (kp, kd, tau_max))
    grids = [np.asarray(t, dtype=float) for t, _ in runs]
    refs = [np.asarray(R, dtype=float) for _, R in runs]
    steps = np.array([t.size - 1 for t in grids])
    h = np.array([t[1] - t[0] for t in grids])
    n, C, dof = int(steps.max()), len(runs), arm.dof
    # the state of run c at step k is row c of q[k] (C, dof); the longest runs first, so the
    # ones still running at step k are the first rows: q[k, :a].T is their (dof, a) batch
    col = np.argsort(-steps, kind="stable")
    row = np.empty(C, dtype=int)
    row[col] = np.arange(C)
    active = np.sum(steps[col][None, :] > np.arange(n)[:, None], axis=1)
    hs = h[col]
    F = np.empty((n, C, dof))  # the reference part of qddot_cmd = F_k - kp q - kd qdot
    q = np.empty((n + 1, C, dof))
    v = np.empty_like(q)
    cmd = np.empty((n, C, dof))
    for c, R in enumerate(refs):
        F[: steps[c], row[c]] = (R[2] + kp * R[0] + kd * R[1]).T[:-1]
        q[0, row[c]], v[0, row[c]] = R[0][:, 0], R[1][:, 0]
    for k in range(n):
        a = active[k]
        qk, vk = q[k, :a].T, v[k, :a].T
        ck = np.asarray(pin.rneaInParallel(1, arm.pool, qk, vk, F[k, :a].T - kp * qk - kd * vk)
                        ).reshape(dof, a)
        cmd[k, :a] = ck.T
        qn, vn = hold(arm, qk, vk, np.minimum(np.maximum(ck, -lim), lim), hs[:a], substeps)
        q[k + 1, :a], v[k + 1, :a] = qn.T, vn.T
    seconds = time.perf_counter() - t0
    out = []
    for c, (t, R) in enumerate(zip(grids, refs, strict=True)):
        m = steps[c]
        qc, cc = q[: m + 1, row[c]].T, cmd[:m, row[c]].T
        e = R[0] - qc
        T = t[-1] - t[0]
        e2 = e * e
        rms = np.sqrt(np.sum(0.5 * (e2[:, 1:] + e2[:, :-1]), axis=1) * h[c] / T)
        peak = np.max(np.abs(e), axis=1)
        joints = {"track_max": peak, "track_rms": rms}
        motion = {"track_max": float(np.max(peak)), "track_rms": float(np.max(rms)),
                  "tau_sat_peak": float(np.max(np.abs(cc) / lim))}
        out.append(Tracking(t, qc, e, np.minimum(np.maximum(cc, -lim), lim), joints, motion, seconds))
    return out
