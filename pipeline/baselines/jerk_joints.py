"""Jerk-limited time-synchronized multi-DOF motion through a via pose with ruckig (community).

ruckig's community version does multi-DOF state-to-state motions (intermediate waypoints are its
pro version's, and a remote service: never used). The motion is two time-synchronized
multi-DOF ruckig trajectories chained at the via pose, from and to rest at the ends:
``q0 -> (via, v_via, a_via) -> final``, every joint under its own |v|, |a|, |j| limit, all
joints passing the via pose together (``Synchronization.Time``, ruckig's default: each leg
lasts as long as its slowest joint's, the other joints' profiles stretched to it).

The via state. Joint by joint, the 1-DOF time-optimal via state ``(v*_i, a*_i)``
(:func:`pipeline.baselines.jerk.ruckig_free_via`) is the best each joint could do alone; once
synchronized, a fast joint need not hurry through the via pose. The via states searched are
``lambda (v*_i, a*_i)`` with one ``lambda`` in [0, 1] for all joints (consistent across joints:
every joint keeps its own direction through the via pose, the same fraction of its own best
state), by :data:`~pipeline.baselines.jerk.GRID` points plus golden section
(:func:`pipeline.baselines.jerk.golden`, bounded and deterministic). Each such state keeps the
limits (``|v| + a^2 / (2 j_max) <= v_max`` holds at lambda = 1, so at any smaller lambda).
``lambda = 0`` is the stop at the via pose and ``lambda = 1`` the joints' own best states, both
candidates: the result is never slower than stopping. Not a certified optimum over all via
states (a 2 dof-dimensional problem); ~85 durations, two ``calculate()`` calls of ~10 us each
on the Panda, ~2 ms a motion.

Through ``k`` via poses (``via`` of shape ``(k, dof)``, :func:`ruckig_joints`): ``k + 1``
synchronized legs, the via states ``lambda_j (v*_ij, a*_ij)`` with one ``lambda_j`` per pose,
``(v*_ij, a*_ij)`` joint i's own 1-DOF chain optimum
(:func:`pipeline.baselines.jerk_waypoints.ruckig_free_waypoints`); the ``lambda_j`` are
searched as the 1-DOF chain's (dynamic programming over a grid, then the pattern search:
:func:`~pipeline.baselines.jerk_waypoints.programme`,
:func:`~pipeline.baselines.jerk_waypoints.pattern`), ``lambda = 0`` (a stop at each pose) a
candidate. docs/model.md, "13.x Baselines through k via points".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from .jerk import JerkResult, Segment, golden, phase_peaks, ruckig_free_via
from .jerk_waypoints import pattern, programme, ruckig_free_waypoints, total

__all__ = ["JointJerkResult", "ruckig_joints"]


@dataclass(frozen=True)
class JointJerkResult:
    """Result of :func:`ruckig_joints` (times in s, arrays of shape (dof,)).

    Attributes
    ----------
    duration : float
        Both legs; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a ruckig result name or ``"error: <msg>"``.
    solve_time : float
        Wall time of the whole search.
    via_time : float
        When the joints pass the (first) via pose.
    scale : float
        The chosen lambda (0: a stop at the via pose; nan for k > 1 poses: ``scales``).
    stop_duration : float
        The duration with a stop at the via pose (lambda = 0).
    via_velocity, via_acceleration : numpy.ndarray
        The joints' state at the via pose (``(k, dof)`` for k > 1 via poses).
    peak_velocity, peak_acceleration, peak_jerk : numpy.ndarray
        Exact per-joint peaks (phase boundaries and in-phase extrema).
    via_times, scales : tuple of float
        Per via pose: when it is passed and its lambda (one entry for one via pose).
    """

    duration: float
    status: str
    solve_time: float
    via_time: float = np.nan
    scale: float = np.nan
    stop_duration: float = np.nan
    via_velocity: np.ndarray | None = None
    via_acceleration: np.ndarray | None = None
    peak_velocity: np.ndarray | None = None
    peak_acceleration: np.ndarray | None = None
    peak_jerk: np.ndarray | None = None
    via_times: tuple = ()
    scales: tuple = ()
    _joints: tuple = field(default=(), repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk: shape ``(order + 1, dof, len(t))``, exact from
        ruckig's phase polynomials (:meth:`pipeline.baselines.jerk.JerkResult.evaluate` per
        joint); at rest at the end points outside ``[0, duration]``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self._joints:
            return np.full((order + 1, 0, t.size), np.nan)
        return np.stack([r.evaluate(t, order) for r in self._joints], axis=1)


def _leg(otg, inp, traj, a, sa, b, sb) -> float:
    """One synchronized ruckig leg from pose ``a`` in state ``sa = (v, a)`` to ``b`` in ``sb``,
    into ``traj``: its duration, ``inf`` where ruckig rejects it or needs a brake
    pre-trajectory (infeasible, not an error)."""
    inp.current_position, inp.current_velocity, inp.current_acceleration = a, *sa
    inp.target_position, inp.target_velocity, inp.target_acceleration = b, *sb
    try:
        res = otg.calculate(inp, traj)
    except RuckigError:
        return math.inf
    if res not in (Result.Working, Result.Finished) or any(
            p.brake.duration > 0 for p in traj.profiles[0]):
        return math.inf
    return float(traj.duration)


class _Legs:
    """Both legs through a via state for all joints: one solver reused, ``inf`` where ruckig
    rejects the state or needs a brake pre-trajectory (infeasible, not an error)."""

    def __init__(self, q0, via, final, v_max, a_max, j_max):
        dof = len(q0)
        self.q0, self.via, self.final, self.dof = list(q0), list(via), list(final), dof
        self.otg, self.inp = Ruckig(dof), InputParameter(dof)
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = (
            list(map(float, x)) for x in (v_max, a_max, j_max))
        self.trajs = (Trajectory(dof), Trajectory(dof))

    def _leg(self, k, a, b, va, aa, vb, ab) -> float:
        return _leg(self.otg, self.inp, self.trajs[k], a, (va, aa), b, (vb, ab))

    def __call__(self, v, a) -> float:
        """Total duration through the via state ``(v, a)`` (lists of dof); keeps the two
        trajectories of the last call in ``self.trajs``."""
        rest = [0.0] * self.dof
        first = self._leg(0, self.q0, self.via, rest, rest, v, a)
        if first == math.inf:
            return first
        return first + self._leg(1, self.via, self.final, v, a, rest, rest)

    def joints(self, j_max) -> tuple:
        """The last call's motion, one :class:`~pipeline.baselines.jerk.JerkResult` per joint
        (exact phases; duration, via time and peaks)."""
        out = []
        for i in range(self.dof):
            phases = [[np.array(getattr(t.profiles[0][i], x), float) for x in "tpvaj"]
                      for t in self.trajs]
            # the second leg starts where this joint's first ends (its own sum: no gap of an ulp)
            segs = (Segment(0.0, *phases[0]), Segment(float(np.sum(phases[0][0])), *phases[1]))
            pv, pa, pj = phase_peaks(segs, float(j_max[i]))
            out.append(JerkResult(segs[-1].t0 + segs[-1].duration, "ok", 0.0, segs[0].duration,
                                  pv, pa, pj, float(segs[0].v[-1]), float(segs[0].a[-1]),
                                  _segments=segs))
        return tuple(out)


def ruckig_joints(q0, via, final, v_max, a_max, j_max) -> JointJerkResult:
    """Jerk-limited time-synchronized motion q0 -> via -> final of every joint (module docstring).

    Parameters
    ----------
    q0, via, final : array_like, shape (dof,)
        The waypoints (poses).
    v_max, a_max, j_max : array_like, shape (dof,)
        Positive per-joint limits.

    Returns
    -------
    JointJerkResult
        Never raises: bad input and ruckig failures are statuses.
    """
    t_start = time.perf_counter()

    def fail(status):
        return JointJerkResult(np.nan, status, time.perf_counter() - t_start)

    try:
        pts = [np.asarray(x, dtype=float).reshape(-1) for x in (q0, via, final)]
        lim = [np.asarray(x, dtype=float).reshape(-1) for x in (v_max, a_max, j_max)]
    except (TypeError, ValueError) as e:
        return fail(f"error: {e}")
    poses = np.asarray(via, dtype=float)
    if poses.ndim == 2 and poses.shape[0] > 1:  # k via poses
        return _chain(pts[0], poses, pts[2], lim, t_start)
    dof = pts[0].size
    if dof == 0 or any(x.size != dof for x in (*pts, *lim)):
        return fail(f"error: waypoints and limits need one value per joint (shapes "
                    f"{[x.size for x in (*pts, *lim)]})")
    if not all(np.all(np.isfinite(x)) for x in pts) or not all(np.all(x > 0) for x in lim):
        return fail("error: positions must be finite and limits > 0")
    best = [ruckig_free_via(*(float(x[i]) for x in (*pts, *lim))) for i in range(dof)]
    if bad := next((r for r in best if not r.ok), None):
        return fail(bad.status)
    v_star = np.array([r.via_velocity for r in best])
    a_star = np.array([r.via_acceleration for r in best])
    legs = _Legs(*pts, *lim)

    def total(s):
        return legs(list(s * v_star), list(s * a_star))

    stop = total(0.0)
    if stop == math.inf:
        return fail("error: ruckig found no motion stopping at the via pose")
    T, s = min((stop, 0.0), (total(1.0), 1.0), golden(total, 0.0, 1.0), key=lambda p: p[0])
    total(s)  # the chosen motion's trajectories
    joints = legs.joints(lim[2])
    v_via = np.array([r.via_velocity for r in joints])
    a_via = np.array([r.via_acceleration for r in joints])
    return JointJerkResult(T, "ok", time.perf_counter() - t_start, joints[0].via_time, s, stop,
                           v_via, a_via, *(np.array([getattr(r, k) for r in joints]) for k in
                                          ("peak_velocity", "peak_acceleration", "peak_jerk")),
                           (joints[0].via_time,), (s,), _joints=joints)


class _Poses:
    """A multi-DOF chain through ``k`` via poses for :func:`~pipeline.baselines.jerk_waypoints.
    programme` and :func:`~pipeline.baselines.jerk_waypoints.pattern`: one coordinate per pose,
    its ``lambda`` (the state ``lambda (v*_j, a*_j)``), synchronized legs between poses."""

    dims = 1

    def __init__(self, poses, lim, v_star, a_star):
        dof = poses.shape[1]
        self.poses, self.v_star, self.a_star = [list(map(float, p)) for p in poses], v_star, a_star
        self.rest = ([0.0] * dof, [0.0] * dof)
        self.otg, self.inp, self.traj = Ruckig(dof), InputParameter(dof), Trajectory(dof)
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = (
            list(map(float, x)) for x in lim)

    def state(self, j, x):
        return list(float(x[0]) * self.v_star[j]), list(float(x[0]) * self.a_star[j])

    def leg(self, i, s0, s1, traj=None) -> float:
        """Leg ``i`` (pose ``i`` -> ``i + 1``) between states ``s0``, ``s1``; ``inf`` where
        ruckig rejects it or needs a brake; into ``traj`` if given."""
        return _leg(self.otg, self.inp, self.traj if traj is None else traj, self.poses[i], s0,
                    self.poses[i + 1], s1)


def _chain(q0, poses, final, lim, t_start) -> JointJerkResult:
    """:func:`ruckig_joints` through ``k > 1`` via poses ``poses`` (k, dof) (module docstring)."""
    def fail(status):
        return JointJerkResult(np.nan, status, time.perf_counter() - t_start)

    dof = q0.size
    if dof == 0 or poses.shape[1] != dof or any(x.size != dof for x in (final, *lim)):
        return fail(f"error: waypoints and limits need one value per joint (shapes "
                    f"{[x.shape for x in (q0, poses, final, *lim)]})")
    if not all(np.all(np.isfinite(x)) for x in (q0, poses, final)) or not all(np.all(x > 0) for x in lim):
        return fail("error: positions must be finite and limits > 0")
    pts = np.concatenate([q0[None], poses, final[None]])  # (k + 2, dof)
    best = [ruckig_free_waypoints(list(pts[:, i]), *(float(x[i]) for x in lim)) for i in range(dof)]
    if bad := next((r for r in best if not r.ok), None):
        return fail(bad.status)
    k = poses.shape[0]
    v_star = np.array([r.via_velocities for r in best]).T  # (k, dof)
    a_star = np.array([r.via_accelerations for r in best]).T
    chain = _Poses(pts, lim, v_star, a_star)
    stop = total(chain, np.zeros((k, 1)))
    if stop == math.inf:
        return fail("error: ruckig found no motion stopping at the via poses")
    x = pattern(chain, programme(chain, np.ones((k, 1, 1))))  # lambda = 0 on the grid: <= stop
    T = total(chain, x)
    states = [chain.rest, *(chain.state(j, row) for j, row in enumerate(x)), chain.rest]
    trajs = [Trajectory(dof) for _ in range(k + 1)]
    for i, traj in enumerate(trajs):
        chain.leg(i, states[i], states[i + 1], traj)
    joints = _joint_results(trajs, lim[2])
    via_times = tuple(float(t) for t in np.cumsum([t.duration for t in trajs])[:-1])
    return JointJerkResult(
        T, "ok", time.perf_counter() - t_start, via_times[0], np.nan, stop, v_star * x,
        a_star * x, *(np.array([getattr(r, k) for r in joints]) for k in
                      ("peak_velocity", "peak_acceleration", "peak_jerk")),
        via_times, tuple(float(s) for s in x[:, 0]), _joints=joints)


def _joint_results(trajs, j_max) -> tuple:
    """The chained legs ``trajs`` as one :class:`~pipeline.baselines.jerk.JerkResult` per joint
    (exact phases; each leg starts where the joint's previous one ends)."""
    out = []
    for i in range(len(j_max)):
        segs, t0 = [], 0.0
        for traj in trajs:
            sg = Segment(t0, *(np.array(getattr(traj.profiles[0][i], x), float) for x in "tpvaj"))
            segs.append(sg)
            t0 += sg.duration
        pv, pa, pj = phase_peaks(segs, float(j_max[i]))
        times = tuple(sg.t0 + sg.duration for sg in segs[:-1])
        out.append(JerkResult(segs[-1].t0 + segs[-1].duration, "ok", 0.0, times[0], pv, pa, pj,
                              float(segs[0].v[-1]), float(segs[0].a[-1]), times,
                              tuple(float(sg.v[-1]) for sg in segs[:-1]),
                              tuple(float(sg.a[-1]) for sg in segs[:-1]), _segments=tuple(segs)))
    return tuple(out)
