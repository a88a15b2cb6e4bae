"""Tracking simulation: the arm's forward dynamics under one controller following a trajectory.

A reference trajectory (``q_ref, qdot_ref, qddot_ref`` on a time grid) is tracked by a
**computed-torque** controller sampled with the integrator, at ``rate`` >= 1 kHz (the Panda's
control interface runs at 1 kHz), the torque held over each step:

    qddot_cmd = qddot_ref + Kp e + Kd edot,     e = q_ref - q,
    tau_cmd   = M(q) qddot_cmd + h(q, qdot)     (one RNEA call: rnea(q, qdot, qddot_cmd)),
    tau       = clip(tau_cmd, -tau_max, tau_max),

and the plant is Pinocchio's articulated-body algorithm, ``qddot = ABA(q, qdot, tau)``,
integrated by semi-implicit (symplectic) Euler: ``qdot += h qddot; q += h qdot``.

Why computed torque and not PD + feed-forward: the gains ``Kp`` (1/s^2) and ``Kd`` (1/s) act on
the joint accelerations, so each joint's error obeys ``e'' + Kd e' + Kp e = 0`` (exact model, no
saturation) whatever its inertia, and the step's stability (``Kd h < 2``) does not depend on the
link: with this URDF (no rotor inertia) joint 7's inertia is ~0.007 kg m^2, and torque-unit PD
gains such as libfranka's example (Kd = 15 N m s/rad) would make explicit damping unstable at
1 kHz (Kd h / I ~ 2.2). The same gains then mean the same closed loop for every method.

The controller's model is the plant's (no model error, no friction): the tracking error comes
from the zero-order hold of the 1 kHz controller and from saturation (first order in the step,
see tests/test_simulation.py). Pinocchio is imported inside the functions, as in
:mod:`pipeline.dynamics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dynamics import Arm

__all__ = ["RATE", "Tracking", "integrate", "time_grid", "track", "TRACK_KEYS", "TRACK_JOINT_KEYS"]

#: Controller and integrator rate (Hz): the step is the largest <= 1 / RATE that ends on T.
RATE = 1000.0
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
        The grid ``k h``, ``k = 0..n-1``, from 0 to the reference's duration.
    q, error : numpy.ndarray, shape (dof, n)
        Simulated positions and ``q_ref - q``.
    tau : numpy.ndarray, shape (dof, n - 1)
        The applied (saturated) torque of each step.
    joints : dict
        ``track_max`` max |e_i|, ``track_rms`` sqrt(1/T int e_i^2 dt) (trapezoid), arrays (dof,).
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


def integrate(arm: Arm, q0, v0, torque: Callable, h: float, steps: int):
    """Semi-implicit Euler on Pinocchio's ABA: ``qdot_{k+1} = qdot_k + h ABA(q_k, qdot_k,
    tau_k)``, ``q_{k+1} = q_k + h qdot_{k+1}``, with ``tau_k = torque(k, q_k, qdot_k)``.

    Returns
    -------
    q, v : numpy.ndarray, shape (dof, steps + 1)
    tau : numpy.ndarray, shape (dof, steps)
        The torques applied.
    """
    import pinocchio as pin  # lazy, as in pipeline.dynamics

    model, data = arm.model, arm.data
    q = np.empty((steps + 1, arm.dof))
    v = np.empty_like(q)
    tau = np.empty((steps, arm.dof))
    q[0], v[0] = q0, v0
    for k in range(steps):
        tau[k] = torque(k, q[k], v[k])
        v[k + 1] = v[k] + h * pin.aba(model, data, q[k], v[k], tau[k])
        q[k + 1] = q[k] + h * v[k + 1]
    return q.T, v.T, tau.T


def track(arm: Arm, t, reference, kp, kd, tau_max) -> Tracking:
    """Track a reference under the computed-torque controller (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        The grid (:func:`time_grid`): uniform, starting at 0.
    reference : array_like, shape (3, dof, n)
        ``q_ref, qdot_ref, qddot_ref`` on the grid; at a jump of qddot_ref, its right limit (the
        acceleration of the step that starts there).
    kp, kd : array_like, shape (dof,)
        Gains (1/s^2, 1/s).
    tau_max : array_like, shape (dof,)
        Torque limits (N m); ``inf``: no saturation.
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

    q, _, tau = integrate(arm, Q[0], V[0], controller, h, t.size - 1)
    e = Q.T - q
    T = t[-1] - t[0]
    e2 = e * e
    rms = np.sqrt(np.sum(0.5 * (e2[:, 1:] + e2[:, :-1]), axis=1) * h / T)
    peak = np.max(np.abs(e), axis=1)
    joints = {"track_max": peak, "track_rms": rms}
    motion = {"track_max": float(np.max(peak)), "track_rms": float(np.max(rms)),
              "tau_sat_peak": float(np.max(np.abs(cmd) / lim))}
    return Tracking(t, q, e, tau, joints, motion, time.perf_counter() - t0)
