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
sub-step changes the maximum tracking error of the shipped Panda motions by < 1 %, see
tests/test_simulation.py). The error ``e_k = q_ref(t_k) - q(t_k)`` is measured at the control
instants.

Why computed torque and not PD + feed-forward: the gains ``Kp`` (1/s^2) and ``Kd`` (1/s) act on
the joint accelerations, so each joint's error obeys ``e'' + Kd e' + Kp e = 0`` (exact model, no
saturation, continuous control) whatever its inertia, and the sampled loop's stability
(``Kd h < 2``) does not depend on the link: with this URDF (no rotor inertia) joint 7's inertia
is ~0.007 kg m^2, and torque-unit PD gains such as libfranka's example (Kd = 15 N m s/rad) would
be unstable at 1 kHz (Kd h / I ~ 2.2). The same gains then mean the same closed loop for every
method.

The controller's model is the plant's (no model error, no friction) and the plant is converged:
the tracking error is what the zero-order hold at the control rate and saturation at tau_max
leave (first order in the control period ``h``, see tests/test_simulation.py). Pinocchio is
imported inside the functions, as in :mod:`pipeline.dynamics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dynamics import Arm

__all__ = ["RATE", "SUBSTEPS", "Tracking", "hold", "integrate", "time_grid", "track", "TRACK_KEYS",
           "TRACK_JOINT_KEYS"]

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


def hold(arm: Arm, q, v, tau, h: float, substeps: int = SUBSTEPS):
    """The plant over one control period of length ``h`` under the held torque ``tau``:
    ``substeps`` classic RK4 steps of ``(q, qdot)' = (qdot, ABA(q, qdot, tau))``; returns
    ``(q, qdot)`` at its end."""
    import pinocchio as pin  # lazy, as in pipeline.dynamics

    model, data, aba = arm.model, arm.data, pin.aba
    dt = h / substeps
    half, sixth = 0.5 * dt, dt / 6.0
    for _ in range(substeps):
        a1 = aba(model, data, q, v, tau)
        v2 = v + half * a1
        a2 = aba(model, data, q + half * v, v2, tau)
        v3 = v + half * a2
        a3 = aba(model, data, q + half * v2, v3, tau)
        v4 = v + dt * a3
        a4 = aba(model, data, q + dt * v3, v4, tau)
        q = q + sixth * (v + 2.0 * (v2 + v3) + v4)
        v = v + sixth * (a1 + 2.0 * (a2 + a3) + a4)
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
        q[k + 1], v[k + 1] = hold(arm, q[k], v[k], tau[k], h, substeps)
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
    import pinocchio as pin  # lazy, as in pipeline.dynamics

    t0 = time.perf_counter()
    t = np.asarray(t, dtype=float)
    Q, V, A = (np.ascontiguousarray(np.asarray(x, float).T) for x in reference)  # (n, dof) each
    kp, kd, lim = (np.asarray(x, dtype=float) for x in (kp, kd, tau_max))
    h = float(t[1] - t[0])
    model, data = arm.model, arm.data
    F = A + kp * Q + kd * V  # qddot_cmd = F_k - kp q - kd qdot, the reference part vectorized
    cmd = np.empty((t.size - 1, arm.dof))

    def controller(k, q, v):
        cmd[k] = pin.rnea(model, data, q, v, F[k] - kp * q - kd * v)
        return np.minimum(np.maximum(cmd[k], -lim), lim)

    q, _, tau = integrate(arm, Q[0], V[0], controller, h, t.size - 1, substeps)
    e = Q.T - q
    T = t[-1] - t[0]
    e2 = e * e
    rms = np.sqrt(np.sum(0.5 * (e2[:, 1:] + e2[:, :-1]), axis=1) * h / T)
    peak = np.max(np.abs(e), axis=1)
    joints = {"track_max": peak, "track_rms": rms}
    motion = {"track_max": float(np.max(peak)), "track_rms": float(np.max(rms)),
              "tau_sat_peak": float(np.max(np.abs(cmd) / lim))}
    return Tracking(t, q, e, tau, joints, motion, time.perf_counter() - t0)
