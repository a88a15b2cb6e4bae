"""Joint torques of a robot arm along sampled trajectories (Pinocchio's rigid-body dynamics).

The arm's model is a URDF with masses and inertias (for the Panda, example-robot-data's, found
among the installed package's files, never downloaded), reduced to the robot file's joints: every
other joint (the Panda's two fingers) is locked at its neutral position (``buildReducedModel``).
Along a trajectory ``q(t)`` with ``qdot, qddot, qdddot``:

* the torques, by the recursive Newton-Euler algorithm (gravity included, no joint friction or
  damping): ``tau = M(q) qddot + C(q, qdot) qdot + g(q)`` (docs/model.md, "Robot dynamics");
* their time derivative, exactly by the chain rule through RNEA's partial derivatives
  (``computeRNEADerivatives``): ``dtau/dt = dtau/dq qdot + dtau/dv qddot + M(q) qdddot``.

Trajectories are samples ``t`` (m,) with profiles ``P`` (4, dof, m) (position, velocity,
acceleration, jerk). Two consecutive samples at the same time are the left and right limits of a
discontinuity (an acceleration jump: a C1 via point, toppra's grid points); the torque jumps there
(its rate is a Dirac, left out of the rate peak) and :func:`torque_summary` reports the jump.
Given the trajectory as a function of time too, :func:`torque_summary` refines each joint's torque
and torque-rate peaks between the samples, as the kinematic peaks are refined
(:mod:`pipeline.core.metrics`): geometric times towards the start of every continuous piece (where
the homotopy's narrow peaks are), then golden section on the brackets of the most promising
samples, the exact RNEA and dtau/dt evaluated at the refined times.

Pinocchio is imported inside the functions: ``python -m pipeline --help`` must not load it.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.metrics import GEOMETRIC, NEAR_ZERO
from ..core.metrics import _extremes as refined_extremes  # the kinematic peaks' golden-section search
from ..errors import RobotError

__all__ = ["Arm", "arm_model", "resolve_urdf", "urdf_beside", "inverse_dynamics", "torque_rate", "gravity",
           "torque_summary", "TorqueSummary", "SUMMARY_KEYS", "JOINT_KEYS"]

#: Motion-level keys of :func:`torque_summary` (scalars).
SUMMARY_KEYS = ("tau_peak_ratio", "tau_rate_peak", "tau_rate_ratio", "tau_jump", "tau_rms", "energy")
#: Per-joint keys of :func:`torque_summary` (arrays of shape (dof,)).
JOINT_KEYS = ("tau_peak", "tau_peak_ratio", "tau_rms")
#: Golden-section steps refining the peaks of :func:`torque_summary`: the bracket (two sample
#: spacings) shrinks 0.618^24 ~ 1e-5-fold, the peak then exact to ~1e-10 relative.
REFINE = 24


@dataclass(frozen=True, eq=False)
class Arm:
    """A reduced Pinocchio model of the arm's joints, with its data and a one-model pool."""

    model: object
    data: object
    pool: object
    urdf: Path
    joint_names: tuple

    @property
    def dof(self) -> int:
        return self.model.nv


@dataclass(frozen=True)
class TorqueSummary:
    """What :func:`torque_summary` finds: ``motion`` scalars, ``joints`` arrays, the series."""

    motion: dict
    joints: dict
    tau: np.ndarray
    tau_rate: np.ndarray


def _is_file_path(spec: str) -> bool:
    """``spec`` names a file path, not ``"<distribution>:<path in it>"``."""
    dist, sep, _ = spec.partition(":")
    return not sep or "/" in dist or "\\" in dist


def urdf_beside(spec: str, directory) -> str:
    """``spec`` with a relative file path taken from ``directory`` (a robot file's own), so a
    robot file and its URDF side by side work from any working directory."""
    if _is_file_path(spec) and not Path(spec).is_absolute():
        return str(Path(directory) / spec)
    return spec


def resolve_urdf(spec: str) -> Path:
    """The file a robot file's ``urdf`` names: ``"<distribution>:<path ending>"`` (a file of an
    installed distribution whose path ends with it) or a plain file path.

    Raises
    ------
    RobotError
        ``urdf: <spec>: <problem>``: the distribution is not installed or holds no such file;
        the path does not exist.
    """
    dist, _, tail = spec.partition(":")
    if _is_file_path(spec):
        path = Path(spec)
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise RobotError(f"urdf: {spec} {what} (allowed: a file path or "
                             f"'<distribution>:<path in it>')")
        return path
    try:
        files = importlib.metadata.files(dist) or []
    except importlib.metadata.PackageNotFoundError:
        raise RobotError(f"urdf: {spec}: the distribution {dist!r} is not installed "
                         f"(pip install {dist})") from None
    found = [f for f in files if str(f).replace("\\", "/").endswith("/" + tail.lstrip("/"))]
    if not found:
        raise RobotError(f"urdf: {spec}: {dist} has no file ending in {tail!r}")
    return Path(found[0].locate())


@contextlib.contextmanager
def _captured_stderr():
    """Collect what C++ code writes to file descriptor 2 (urdfdom prints its parse errors there,
    which would put lines before a one-line error); yields a list filled with the text on exit."""
    text = []
    with tempfile.TemporaryFile() as sink:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            yield text
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text.append(sink.read().decode("utf-8", "replace"))


def _urdf_model(pin, spec: str, path: Path):
    """Pinocchio's model of the URDF file, or a one-line :class:`RobotError` with its reason."""
    with _captured_stderr() as printed:
        try:
            return pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as e:
            error = str(e)
    reasons = [line.strip().removeprefix("Error:").strip() for line in printed[0].splitlines()
               if line.strip().startswith("Error:")]
    why = "; ".join([*reasons, error] if reasons else [error])
    raise RobotError(f"urdf: {spec}: not a URDF Pinocchio can read: {' '.join(why.split())}")


@functools.lru_cache(maxsize=8)
def arm_model(urdf: str, joint_names: tuple) -> Arm:
    """The URDF's model reduced to ``joint_names`` (in this order; other joints locked at neutral).

    Cached per process: a worker builds it once (~1 ms). :func:`pipeline.robot.robots.load_robot`
    builds it when it reads a robot file with a ``urdf``, so a robot file whose model is missing
    or does not fit fails at load, not as NaN torques.

    Raises
    ------
    RobotError
        ``urdf: <spec>: <problem>``: Pinocchio is missing; the URDF cannot be found or read,
        lacks some of the joints, or orders them otherwise.
    """
    try:
        import pinocchio as pin  # lazy: a heavy library, not for `--help`
    except ImportError as e:
        raise RobotError(f"urdf: {urdf}: Pinocchio is not importable ({e}; pip install pin)") from None
    path = resolve_urdf(urdf)
    full = _urdf_model(pin, urdf, path)
    names = [full.names[i] for i in range(1, full.njoints)]
    missing = [n for n in joint_names if n not in names]
    if missing:
        raise RobotError(f"urdf: {urdf}: the robot file names joints {', '.join(joint_names)}; "
                         f"the URDF has none of {', '.join(missing)} "
                         f"(it has: {', '.join(names) or 'no joints'})")
    lock = [full.getJointId(n) for n in names if n not in joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    kept = tuple(model.names[i] for i in range(1, model.njoints))
    if kept != tuple(joint_names) or model.nq != model.nv or model.nv != len(joint_names):
        raise RobotError(f"urdf: {urdf}: joints {', '.join(kept)}: need the robot file's "
                         f"{', '.join(joint_names)} in this order, one coordinate each")
    return Arm(model, model.createData(), pin.ModelPool(model, 1), path, tuple(joint_names))


def _columns(x, dof):
    x = np.asarray(x, dtype=float)
    return np.asfortranarray(x.reshape(dof, -1))


def inverse_dynamics(arm: Arm, q, v, a) -> np.ndarray:
    """Torques ``tau = M(q) a + C(q, v) v + g(q)`` by RNEA at every sample, shape (dof, m).

    ``q, v, a`` of shape (dof, m) (or (dof,)); Pinocchio's batch RNEA on one thread (a worker
    process is the unit of parallelism here): ~1.5 us a sample on the Panda.
    """
    import pinocchio as pin  # lazy, as in arm_model

    shape = np.shape(q)
    q, v, a = (_columns(x, arm.dof) for x in (q, v, a))
    return np.asarray(pin.rneaInParallel(1, arm.pool, q, v, a)).reshape(shape)


def gravity(arm: Arm, q) -> np.ndarray:
    """Generalized gravity ``g(q)`` (the torques that hold the arm at rest), shape of ``q``."""
    z = np.zeros_like(np.asarray(q, dtype=float))
    return inverse_dynamics(arm, q, z, z)


def torque_rate(arm: Arm, q, v, a, j) -> np.ndarray:
    """``dtau/dt = dtau/dq v + dtau/dv a + M(q) j`` at every sample, shape (dof, m).

    Exact: Pinocchio's analytic partial derivatives of RNEA (``computeRNEADerivatives``) chained
    with the trajectory's derivatives. One call a sample (~8 us on the Panda).
    """
    import pinocchio as pin  # lazy, as in arm_model

    shape = np.shape(q)
    q, v, a, j = (np.ascontiguousarray(np.asarray(x, float).reshape(arm.dof, -1).T)
                  for x in (q, v, a, j))
    out = np.empty_like(q)
    model, data = arm.model, arm.data
    for k in range(q.shape[0]):  # the returned matrices are data's buffers: used at once
        dq, dv, M = pin.computeRNEADerivatives(model, data, q[k], v[k], a[k])
        out[k] = dq @ v[k] + dv @ a[k] + M @ j[k]
    return out.T.reshape(shape)


def _pieces(t) -> list:
    """Index ranges ``(i, j)`` (inclusive) of the continuous pieces of non-decreasing samples
    ``t``: split between two samples at the same time (the sides of a discontinuity)."""
    cut = np.flatnonzero(np.diff(t) == 0)
    return list(zip(np.r_[0, cut + 1].tolist(), np.r_[cut, t.size - 1].tolist(), strict=True))


def _refined_peaks(quantities, profile, t, Y, iters: int) -> np.ndarray:
    """Per quantity and joint ``max |Y_k,i|`` over samples ``t`` (m,) of ``Y`` (K, dof, m), refined
    between the samples: on every continuous piece (:func:`_pieces`), its samples and
    ``GEOMETRIC * m`` geometric times towards its start (where the homotopy's terms start and can
    peak within a sample spacing, as in :mod:`pipeline.core.metrics`), then the golden-section
    search of :func:`pipeline.core.metrics.trajectory_metrics` (its most promising samples, their
    brackets; all quantities and joints in one profile evaluation a step).
    ``quantities(profile(times))`` (K, dof, m') gives the exact values at any sorted times.
    Never below the best sample. Returns (K, dof)."""
    K, dof = Y.shape[:2]
    diag = np.arange(dof)

    def at(tq, _side):  # tq (dof, c): joint n's times -> (K, dof, c), joint n's values there
        flat = tq.ravel()
        order = np.argsort(flat, kind="stable")
        values = np.empty((K, dof, flat.size))
        values[..., order] = quantities(profile(flat[order]))
        return values.reshape(K, dof, dof, -1)[:, diag, diag]

    peak = np.max(np.abs(Y), axis=2)
    targets = tuple((k, 0) for k in range(K))
    near = np.geomspace(NEAR_ZERO, 1.0, max(2, int(GEOMETRIC * t.size)))[:-1]
    for i, j in _pieces(t):
        ts, Ys = t[i: j + 1], Y[..., i: j + 1]
        if t[j] > t[i]:  # the geometric times, strictly inside the piece
            extra = t[i] + (t[j] - t[i]) * near
            extra = extra[(extra > t[i]) & (extra < t[j])]
            ts = np.concatenate([ts, extra])
            order = np.argsort(ts, kind="stable")
            ts = ts[order]
            Ys = np.concatenate([Ys, quantities(profile(extra))], axis=2)[..., order]
        tt = np.broadcast_to(ts, (dof, ts.size))
        lo, hi = np.full(dof, t[i]), np.full(dof, t[j])
        found = refined_extremes(at, None, tt, Ys, lo, hi, iters, targets=targets)
        peak = np.maximum(peak, np.stack([np.abs(found[tg][1]) for tg in targets]))
    return peak


def torque_summary(arm: Arm, t, P, tau_max, tau_rate_max, *, rate_every: int = 1, profile=None,
                   refine: int = REFINE) -> TorqueSummary:
    """Torque figures of one sampled multi-joint trajectory against the arm's limits.

    Parameters
    ----------
    t : array_like, shape (m,)
        Non-decreasing sample times; two equal times are the two sides of a discontinuity.
    P : array_like, shape (4, dof, m)
        Position, velocity, acceleration, jerk (one-sided at a discontinuity).
    tau_max, tau_rate_max : array_like, shape (dof,)
        Torque and torque-rate limits (N m, N m/s).
    rate_every : int
        Evaluate dtau/dt on every ``rate_every``-th sample only (its cost is ~5 times RNEA's).
    profile : callable, optional
        ``profile(t) -> (4, dof, m)``, the same trajectory at any sorted times ``t`` (m,) (any
        side at a discontinuity: only times between samples are asked for). Given, each joint's
        ``tau_peak`` and (with ``rate_every = 1``) its peak |dtau_i/dt| are refined between the
        samples by ``refine`` golden-section steps (:func:`_refined_peaks`); otherwise they are
        the samples' maxima.

    Returns
    -------
    TorqueSummary
        ``joints`` (:data:`JOINT_KEYS`, arrays (dof,)): ``tau_peak`` max |tau_i|,
        ``tau_peak_ratio`` = tau_peak / tau_max, ``tau_rms`` sqrt(1/T int tau_i^2 dt), and
        ``tau_rate_peak`` max |dtau_i/dt| (not a results column).
        ``motion`` (:data:`SUMMARY_KEYS`, scalars): ``tau_peak_ratio`` the worst joint's,
        ``tau_rate_peak`` max |dtau_i/dt| over joints and times (the smooth part),
        ``tau_rate_ratio`` the worst joint's peak over its limit, ``tau_jump`` the largest |tau_i|
        jump at a discontinuity (0 if none), ``tau_rms`` sqrt(1/T int |tau|^2 dt) over all
        joints, ``energy`` int |tau . qdot| dt (J). Integrals by the trapezoid rule over the
        samples (a quadrature of a known integrand; zero-width intervals add nothing). ``tau``
        (dof, m) and ``tau_rate`` (dof, m') are the series.
    """
    t = np.asarray(t, dtype=float)
    P = np.asarray(P, dtype=float)
    tau_max, tau_rate_max = (np.asarray(x, float) for x in (tau_max, tau_rate_max))
    tau = inverse_dynamics(arm, P[0], P[1], P[2])
    pick = slice(None, None, max(1, int(rate_every)))
    rate = torque_rate(arm, P[0][:, pick], P[1][:, pick], P[2][:, pick], P[3][:, pick])
    T = t[-1] - t[0]
    dt = np.diff(t)

    def integral(y):  # trapezoid over the samples, along the last axis
        return np.sum(0.5 * (y[..., 1:] + y[..., :-1]) * dt, axis=-1)

    same = np.flatnonzero(dt == 0)
    jump = float(np.max(np.abs(tau[:, same + 1] - tau[:, same]))) if same.size else 0.0
    peak = np.max(np.abs(tau), axis=1)
    rate_peak = np.max(np.abs(rate), axis=1)
    if profile is not None and pick.step == 1:
        peak, rate_peak = _refined_peaks(
            lambda Q: np.stack([inverse_dynamics(arm, *Q[:3]), torque_rate(arm, *Q[:4])]),
            profile, t, np.stack([tau, rate]), refine)
    elif profile is not None:
        (peak,) = _refined_peaks(lambda Q: inverse_dynamics(arm, *Q[:3])[None], profile, t,
                                 tau[None], refine)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms_joint = np.sqrt(integral(tau**2) / T) if T > 0 else np.abs(tau[:, 0])
        rms = float(np.sqrt(integral(np.sum(tau**2, axis=0)) / T) if T > 0
                    else np.linalg.norm(tau[:, 0]))
    joints = {"tau_peak": peak, "tau_peak_ratio": peak / tau_max, "tau_rms": rms_joint,
              "tau_rate_peak": rate_peak}
    motion = {"tau_peak_ratio": float(np.max(peak / tau_max)), "tau_rate_peak": float(np.max(rate_peak)),
              "tau_rate_ratio": float(np.max(rate_peak / tau_rate_max)), "tau_jump": jump,
              "tau_rms": rms, "energy": float(integral(np.abs(np.sum(tau * P[1], axis=0))))}
    return TorqueSummary(motion, joints, tau, rate)
