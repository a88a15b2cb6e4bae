"""Multi-joint motions: a design per joint, shared ``t_v`` and ``t_s``, the slowest joint first.

Each joint ``j`` has its own waypoints ``q0_j -> via_j -> final_j`` and its own limits (a
:class:`pipeline.robot.robots.Robot`); all joints share ``t_v`` and ``t_s`` so they pass the via pose
together.  With ``k`` via poses (``via`` of shape ``(k, dof)``, ``t_v`` one time per pose) every
joint passes its ``k`` via angles at the shared via times (its design has ``k`` via terms,
docs/model.md "13.y Designs through k via points"); Williams' polynomial is then its degree
5 + k generalization, and ruckig's multi-DOF motion passes every via pose.

With ``minimize = "t_s"`` every moving joint's shortest feasible ``t_s`` is designed
(:func:`pipeline.design.design`, ``t_v / t_s`` fixed), the slowest joint sets the motion's
``t_s`` and every other joint is designed again at that ``t_s`` for the lowest peak jerk under its
limits (if some joint cannot meet its goals there, ``t_s`` is stretched by :data:`STRETCH`
and all joints designed again: feasibility in ``t_s`` need not be monotone, the method is not
time-unit invariant).  Otherwise each joint is designed at the given times with the study's
objective.  ``time_unit``: a number ``u`` is every joint's (the model in ``t / u``, docs/model.md
"15. Time scale"); ``"scale"`` (with ``minimize = "t_s"``) ties the unit to the duration: the
given times are the model's, each moving joint's shortest scale ``lambda*_j`` is closed form
(:mod:`pipeline.design.scale`), the slowest sets ``lambda = max_j lambda*_j`` and every other
joint is designed again at ``lambda t_v, lambda t_s`` with ``time_unit = lambda`` for the lowest
peak jerk under its limits ("15.1"); a stretch then scales the unit with the times.

The baseline is toppra's multi-DOF time-optimal retiming of the same joint-space path under the
same per-joint |v|, |a| limits (:func:`pipeline.baselines.toppra_joints.retime_joint_path`);
the jerk-limited one is ruckig's time-synchronized multi-DOF motion through the via pose under
the robot's |v|, |a|, |j| limits (:func:`pipeline.baselines.jerk_joints.ruckig_joints`, its own
path, not the design's).

For a robot file with a dynamic model (``urdf``, ``tau_max``, ``tau_rate_max``) every multi-joint
trajectory of the motion gets its joint torques (:func:`motion_dynamics`): the homotopy design,
Williams' polynomial per joint at the same t_v, t_s, toppra's kinematic retiming, and toppra
retiming the same path under the torque limits too
(:func:`pipeline.baselines.toppra_torque.retime_torque_path`). With controller gains in the robot
file (``[control]``) each of them is also tracked by the simulated arm under one computed-torque
controller at 1 kHz, its torque held over each period, the arm a converged continuous plant
(:func:`motion_tracking`, :func:`pipeline.robot.simulation.track_many`).

Goals with dynamics (robot file with a dynamic model): ``tau_max = "robot"`` (hard: every joint
within :data:`~pipeline.design.goals.TAU_MARGIN` of its torque limit) and the motion objectives
``tau_peak``, ``tau_rate_peak``, ``energy`` (:data:`~pipeline.design.goals.MOTION_OBJECTIVES`).
Torques couple all joints, the per-joint search does not see them: each joint is first designed
for its kinematic goals as above (for a dynamic objective: lowest peak jerk), then the motion is
chosen among candidates by :func:`choose_dynamic` -- per joint the designs of
:data:`CANDIDATE_OBJECTIVES` at the same times, combined by coordinate descent over the joints
(at most :data:`SWEEPS` sweeps, starting from the kinematic design, so never worse than it),
ranked by the torque-limit violation first and the dynamic objective second, each combination
measured by :func:`pipeline.robot.dynamics.torque_summary` at :data:`DYNAMICS_SAMPLES` samples (the
chosen motion's reported peaks are then refined between the samples).  When no
combination meets ``tau_max``, ``t_v`` and ``t_s`` are stretched together by the factor that
would bring the inertial torque (``tau - g(q)``, ~ 1 / stretch^2 at fixed shapes) within the
limit left by gravity at every sample, clipped to [:data:`STRETCH`, :data:`STRETCH_TORQUE`], and
every joint designed again, at most :data:`RETRIES` times (t_s is then feasible, not the
shortest feasible); gravity alone above the limit on the designed path is an infeasible status.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from ..baselines.jerk_joints import ruckig_joints
from ..baselines.toppra_joints import joint_lower_bound, retime_joint_path
from ..baselines.toppra_motion import segment_profiles
from ..baselines.williams import polynomial_profile, williams_coefficients, williams_through
from ..core.paths import joint_inputs, joint_path, via_sides
from ..core.sampling import joint_trajectory, sample_frame, sampled
from ..core.solvers import solve_batch
from ..errors import DesignError, RobotError, UsageError, one_line
from ..robot.dynamics import arm_model, gravity, torque_summary
from ..robot.simulation import RATE, SUBSTEPS, time_grid, track_many
from .evaluation import evaluate_one
from .goals import MOTION_OBJECTIVES, TAU_MARGIN, Goals, motion_goal_problems
from .result import Design
from .scale import SCALE
from .search import design
from .space import check_unit

__all__ = ["MotionDesign", "design_motion", "motion_dynamics", "motion_tracking",
           "homotopy_profiles", "homotopy_reference", "williams_profiles", "williams_reference",
           "retimed_profiles", "choose_dynamic", "motion_reference", "TRAJECTORIES",
           "STRETCH", "STRETCH_TORQUE", "RETRIES", "DYNAMICS_SAMPLES",
           "DYNAMICS_METHODS", "CANDIDATE_OBJECTIVES", "SWEEPS"]

#: With minimize = "t_s": when a joint cannot be designed at the slowest joint's t_s, every
#: joint is designed again at STRETCH times that t_s, at most RETRIES times.
STRETCH = 1.05
RETRIES = 10

#: tau_max = "robot": the largest stretch of t_v, t_s a retry takes (the estimate keeps the
#: shapes, the redesigned ones are often gentler: smaller steps find a shorter feasible t_s).
STRETCH_TORQUE = STRETCH**3

#: Samples of [0, t_s] of the homotopy and Williams' polynomial for their torques (t_v twice).
DYNAMICS_SAMPLES = 1001
#: The motion's multi-joint trajectories whose torques are computed, by their column prefix.
DYNAMICS_METHODS = ("homotopy", "williams", "toppra", "toppra_torque", "ruckig")
#: The motion's trajectories that can be sampled (:func:`motion_reference`): the same names.
TRAJECTORIES = DYNAMICS_METHODS
#: dtau/dt on every RATE_EVERY-th of toppra's samples (9 a grid segment; ~5 RNEAs a sample).
RATE_EVERY = 4
#: Dynamic goals: each joint's candidate shapes are its designs for these kinematic objectives
#: (at the motion's times, under its kinematic goals); the first is the default design.
CANDIDATE_OBJECTIVES = ("j_peak", "a_peak", "v_peak")
#: Coordinate-descent sweeps over the joints when choosing among the candidates.
SWEEPS = 2
#: The motion-level torque figure (:data:`pipeline.robot.dynamics.SUMMARY_KEYS`) of each objective.
_DYNAMIC_VALUE = {"tau_peak": "tau_peak_ratio", "tau_rate_peak": "tau_rate_ratio", "energy": "energy"}


@dataclass
class MotionDesign:
    """Designs of every joint of one motion.

    Attributes
    ----------
    t_v, t_s : float
        The shared times (``t_v``: an array of ``k`` for ``k`` via poses).
    joints : list of Design
        Per joint (a joint that does not move has a constant trajectory and status
        ``"optimal"``).
    slowest : int or None
        The joint that set ``t_s`` (``minimize = "t_s"``), else None.
    status, message : str
        ``"optimal"`` when every joint meets its goals, else ``"infeasible"`` and why (joint
        names first).
    toppra : JointRetimeResult or None
        Multi-DOF time-optimal retiming of the designed path; ``lower_bound`` its exact 1-DOF
        bound.
    ruckig : JointJerkResult or None
        ruckig's jerk-limited multi-DOF motion through the via pose.
    dynamics : dict
        Method (:data:`DYNAMICS_METHODS`) to its :class:`pipeline.robot.dynamics.TorqueSummary`, whose
        ``tau`` (dof, m) is sampled at ``torque_times[method]`` (m,).
    tracking : dict
        Method to its :class:`pipeline.robot.simulation.Tracking` (``t``, ``error``: the series).
    tau_max : {"none", "robot"}
        The torque goal; ``candidates``: the candidate motions measured by the dynamic goals.
    time_unit : float or None
        Every joint's seconds per model time unit (None: the article's, 1).
    """

    t_v: float
    t_s: float
    joints: list
    slowest: int | None
    status: str
    message: str
    toppra: object = None
    lower_bound: float = math.nan
    toppra_torque: object = None
    ruckig: object = None
    dynamics: dict = field(default_factory=dict)
    torque_times: dict = field(default_factory=dict)
    dynamics_status: str = "none: the robot file has no dynamic model"
    dynamics_seconds: float = math.nan
    tracking: dict = field(default_factory=dict)
    tracking_status: str = "none: the robot file has no [control] gains"
    tracking_seconds: float = math.nan
    tau_max: str = "none"
    candidates: int = 0
    time_unit: float | None = None
    names: list = field(default_factory=list)
    waypoints: dict | None = None
    units: str = "rad"

    def reference(self, method: str = "homotopy"):
        """``(duration, f(t, order))`` of one of the motion's trajectories
        (:data:`TRAJECTORIES`; :func:`motion_reference`)."""
        retimed = {"toppra": self.toppra, "toppra_torque": self.toppra_torque,
                   "ruckig": self.ruckig}.get(method)
        if method == "toppra_torque" and retimed is None:
            raise UsageError(f"method = {method!r}: not computed (the robot file has no dynamic "
                             "model)")
        return motion_reference(method, [d.best for d in self.joints], self.t_v, self.t_s,
                                waypoints=self.waypoints, time_unit=self.time_unit,
                                retimed=retimed)

    def sample(self, rate: float, method: str = "homotopy"):
        """The motion at a control rate (Hz) as a DataFrame: ``t`` and per joint ``q_<name>``,
        ``v_..``, ``a_..``, ``j_..`` (:func:`pipeline.core.sampling.sample_frame`) at ``k / rate``
        up to the motion's duration and the duration last, in the robot's units and seconds;
        at a via time the right limit."""
        t, P = self._sampled(rate, method)
        u = self.units
        return sample_frame(t, P, self.names, attrs={
            "method": method, "joint_names": list(self.names),
            "units": {"t": "s", "q": u, "v": f"{u}/s", "a": f"{u}/s^2", "j": f"{u}/s^3"}})

    def to_joint_trajectory(self, rate: float, method: str = "homotopy", frame_id: str = ""):
        """:meth:`sample` as a ``trajectory_msgs/JointTrajectory``
        (:func:`pipeline.core.sampling.joint_trajectory`)."""
        t, P = self._sampled(rate, method)
        return joint_trajectory(t, P, self.names, units=self.units, frame_id=frame_id)

    def _sampled(self, rate, method):
        duration, f = self.reference(method)
        return sampled(duration, rate, lambda t: f(t, order=3))


def _design_one(problem, goals, search) -> Design:
    return _constant(problem, goals) if _still(problem) else design(problem, goals, **search)


def _designs(calls, search, workers=None) -> list[Design]:
    """:func:`pipeline.design.design` of every ``(problem, goals)`` (a joint that does not move:
    :func:`_constant`), in up to ``workers`` forked processes (:func:`design_motion`'s
    ``workers``); each search is seeded, so the designs do not depend on where they ran."""
    if workers is None:
        workers = 1 if mp.parent_process() is not None else (os.cpu_count() or 1)
    moving = sum(not _still(p) for p, _ in calls)
    if workers < 2 or moving < 2 or mp.current_process().daemon:  # a daemon has no children
        return [_design_one(p, g, search) for p, g in calls]
    with ProcessPoolExecutor(max_workers=min(int(workers), moving),
                             mp_context=mp.get_context("fork")) as ex:
        return list(ex.map(_design_one, *zip(*calls, strict=True), [search] * len(calls)))


def _still(problem) -> bool:
    return problem["q0"] == problem["final"] and bool(np.all(np.asarray(problem["via"]) == problem["q0"]))


def _constant(problem, goals) -> Design:
    """A joint that does not move: any valid shape gives the constant trajectory (``time_unit =
    "scale"``: at the model's times)."""
    k = np.size(problem["via"]) if np.ndim(problem["via"]) else 0
    via_shape = {"n_v": [2.0] * k, "a_v": [0.0] * k} if k else {"n_v": 2.0, "a_v": 0.0}
    best = {**problem, "n": 2.0, "a": 0.0, **via_shape}
    if best.get("time_unit") == SCALE:
        del best["time_unit"]
    return Design("optimal", "", best, evaluate_one(best, goals)[0], goals=goals)


def _times(t_v):
    """The shared via time (a float) or via times (a float array of ``k``)."""
    return float(t_v) if np.ndim(t_v) == 0 else np.asarray(t_v, float)


def _poses(waypoints, t_v) -> tuple:
    """``(q0, via, final)`` as float arrays, ``via`` of shape ``(dof,)`` or ``(k, dof)`` with one
    time per via pose; DesignError for unequal lengths."""
    q0, via, final = (np.asarray(waypoints[k], float) for k in ("q0", "via", "final"))
    k = via.shape[0] if via.ndim == 2 else 0
    if via.ndim > 2 or (k and np.ndim(t_v) != 1) or (k and len(t_v) != k) or \
            (not k and np.ndim(t_v) != 0):
        raise DesignError(f"t_v = {t_v!r}: one time per via pose (via has "
                          f"{k or 'one pose'}{' poses' if k else ''})")
    if via.shape[-1] != q0.shape[0] or final.shape != q0.shape:
        raise DesignError(f"via: {via.shape[-1]} positions a pose, q0 has {q0.shape[0]} and final "
                          f"{final.shape[0]}: give one position per joint")
    return q0, via, final


def design_motion(waypoints, t_v: float, t_s: float, robot, *, continuity="C0", rest="none",
                  no_overshoot=False, minimize="j_peak", tau_max="none", names=None,
                  time_unit=None, workers: int | None = None, **search) -> MotionDesign:
    """Design every joint of a motion through a via pose.

    Parameters
    ----------
    waypoints : dict of str to array_like, shape (dof,)
        ``q0``, ``via`` and ``final`` per joint.
    t_v, t_s : float
        Shared times (with ``minimize = "t_s"``: the initial guess; ``t_v / t_s`` is kept).
    robot : pipeline.robot.robots.Robot
        Each joint's limits and position range (hard goals of its design).
    continuity, rest, no_overshoot, minimize :
        The shared goals (:class:`pipeline.design.Goals`); ``minimize`` may also be a motion
        objective (:data:`~pipeline.design.goals.MOTION_OBJECTIVES`).
    tau_max : {"none", "robot"}
        ``"robot"``: every joint's torque within TAU_MARGIN of the robot file's limit (hard).
    time_unit : float or "scale", optional
        Seconds per model time unit of every joint; ``"scale"`` with ``minimize = "t_s"``: the
        given times are the model's and the unit scales with the duration (module docstring).
    names : sequence of str, optional
        Joint names for messages (default: the robot's).
    workers : int, optional
        Processes that design the joints of a stage at once (forked; the results are the same
        as one process's).  Default: every core, or 1 in a process that multiprocessing started
        (a runner's worker: the runner runs its motions side by side already); a daemonic
        process (a ``multiprocessing.Pool`` worker) always designs in itself.
    **search
        Passed to :func:`pipeline.design.design` (seed, population, generations).

    Raises
    ------
    DesignError
        A dynamic goal without a robot dynamic model, an unknown ``tau_max``, a bad
        ``time_unit`` or ``"scale"`` without ``minimize = "t_s"``.
    """
    wrong = motion_goal_problems(minimize, tau_max, robot)
    if wrong:
        raise DesignError("{}: {}".format(*wrong[0]))
    scaled = time_unit is not None and check_unit(time_unit) == SCALE
    if scaled and minimize != "t_s":
        raise DesignError(f"time_unit = {SCALE!r} with minimize = {minimize!r}: the unit scales "
                          'with the duration only for minimize = "t_s"')
    unit = None if time_unit is None or scaled else check_unit(time_unit)
    dynamic = minimize in MOTION_OBJECTIVES or tau_max == "robot"
    objective, minimize = minimize, "j_peak" if minimize in MOTION_OBJECTIVES else minimize
    names = list(names or robot.joint_names)
    dof = robot.dof
    q0, via, final = _poses(waypoints, t_v)
    k = via.shape[0] if via.ndim == 2 else 0
    t_v = _times(t_v)
    problems = [{"q0": float(q0[j]), "via": [float(x) for x in via[:, j]] if k else float(via[j]),
                 "final": float(final[j]), "t_v": t_v.tolist() if k else t_v, "t_s": float(t_s)}
                for j in range(dof)]
    joint_goals = [Goals(continuity=continuity, rest=rest, no_overshoot=no_overshoot,
                         minimize=minimize, v_max=float(robot.v_max[j]),
                         a_max=float(robot.a_max[j]), j_max=float(robot.j_max[j]),
                         q_min=float(robot.q_min[j]), q_max=float(robot.q_max[j]))
                   for j in range(dof)]

    def problem(j, at_t_v, at_t_s, u):
        p = {**problems[j], "t_v": at_t_v.tolist() if k else at_t_v, "t_s": at_t_s}
        if u is not None:
            p["time_unit"] = u
        return p

    def many(calls):
        """The design of joint ``j`` at ``t_v, t_s`` (time unit ``u``) for ``goals``, of every
        ``(j, t_v, t_s, goals, u)``, the searches side by side (:func:`_designs`)."""
        return _designs([(problem(j, a, b, u), g) for j, a, b, g, u in calls], search, workers)

    def at(x):
        """``(t_v, t_s, time_unit)`` at the slowest joint's scale ``x``: ``lambda`` (scaled), or
        its ``t_s`` (a fixed unit)."""
        return (t_v * x, float(t_s) * x, x) if scaled else (x * t_v / t_s, x, unit)

    slowest = None
    if minimize == "t_s":
        first = many([(j, t_v, t_s, joint_goals[j], SCALE if scaled else unit) for j in range(dof)])
        moving = [j for j in range(dof) if not _still(problems[j])]
        slowest = max(moving, key=lambda j: first[j].best["t_s"]) if moving else 0
        x = (first[slowest].best["time_unit" if scaled else "t_s"] if moving else
             1.0 if scaled else float(t_s))
        Tv, T, u = at(x)
        fixed = [replace(g, minimize="j_peak") for g in joint_goals]
        others = iter(many([(j, Tv, T, fixed[j], u) for j in range(dof) if j != slowest]))
        joints = [first[j] if j == slowest else next(others) for j in range(dof)]
        for _ in range(RETRIES):  # feasibility in t_s need not be monotone: stretch and retry
            if all(d.status == "optimal" for d in joints):
                break
            x *= STRETCH
            Tv, T, u = at(x)
            joints = many([(j, Tv, T, fixed[j], u) for j in range(dof)])
    else:
        T, Tv, u = float(t_s), t_v, unit
        joints = many([(j, Tv, T, joint_goals[j], u) for j in range(dof)])
    torque, count = "", 0
    if dynamic:
        cands = [objective] if objective in MOTION_OBJECTIVES else []
        fixed = [replace(g, minimize="j_peak" if minimize == "t_s" else minimize) for g in joint_goals]
        joints, Tv, T, u, torque, count = _dynamic_stage(
            robot, names, joints, (Tv, T, u), objective, tau_max, fixed[0].minimize,
            lambda at_t_v, at_t_s, at_u, calls: many(
                [(j, at_t_v, at_t_s, replace(fixed[j], minimize=o), at_u) for j, o in calls]),
            extra=CANDIDATE_OBJECTIVES if cands else (), scaled=scaled)
    bad = [f"{names[j]}: {d.message or d.status}" for j, d in enumerate(joints)
           if d.status != "optimal"] + ([torque] if torque else [])
    out = MotionDesign(t_v=Tv, t_s=T, joints=joints, slowest=slowest,
                       status="infeasible" if bad else "optimal", message="; ".join(bad),
                       tau_max=tau_max, candidates=count, time_unit=u, names=names,
                       waypoints={"q0": q0, "via": via, "final": final}, units=robot.units)
    s, Q, dQ = joint_path([d.best for d in joints], Tv, T, time_unit=u)
    out.lower_bound = joint_lower_bound(s, Q, dQ, robot.v_max, robot.a_max)
    out.toppra = retime_joint_path(s, Q, dQ, robot.v_max, robot.a_max)
    out.ruckig = ruckig_joints(q0, via, final, robot.v_max, robot.a_max, robot.j_max)
    if robot.has_dynamics:
        motion_dynamics(out, robot, waypoints, path=(s, Q, dQ))
    return out


def _dynamic_stage(robot, names, joints, times, objective, tau_max, first, redesign, extra=(),
                   scaled=False):
    """The dynamic goals' choice (module docstring): ``(joints, t_v, t_s, time_unit, message,
    count)``, ``message`` empty when ``tau_max`` holds (or is not a goal), ``count`` the motions
    measured.

    ``times`` is ``(t_v, t_s, time_unit)`` (unit None: 1); ``redesign(t_v, t_s, time_unit,
    calls)`` designs each ``(j, objective)`` of ``calls`` (joint ``j`` at those times for a
    kinematic objective), side by side; ``first`` is the
    objective the given ``joints`` were designed for (again so after a stretch), ``extra`` the
    other candidates' objectives; ``scaled``: a stretch scales the unit with the times."""
    t_v, t_s, unit = times
    arm = arm_model(robot.urdf, robot.joint_names)
    limit = TAU_MARGIN * np.asarray(robot.tau_max, float) if tau_max == "robot" else None
    count = 0
    for attempt in range(RETRIES + 1):
        if attempt:
            joints = redesign(t_v, t_s, unit, [(j, first) for j in range(len(joints))])
        others = [o for o in extra if o != first]
        found = iter(redesign(t_v, t_s, unit, [(j, o) for j in range(len(joints)) for o in others]))
        cands = [_distinct([d] + [c for c in [next(found) for _ in others] if c.status == "optimal"])
                 for d in joints]
        choice, summary, t, P, n = choose_dynamic(arm, robot, cands, t_v, t_s, objective, limit,
                                                  time_unit=unit)
        count += n
        joints = [cands[j][k] for j, k in enumerate(choice)]
        if limit is None or np.all(summary.joints["tau_peak"] <= limit):
            return joints, t_v, t_s, unit, "", count
        g = gravity(arm, P[0])
        g_peak = np.max(np.abs(g), axis=1)
        if np.any(g_peak >= limit):
            j = int(np.argmax(g_peak / limit))
            return joints, t_v, t_s, unit, (
                f"tau_max = robot: gravity alone needs {g_peak[j]:.4g} N m at {names[j]} on the "
                f"designed path, above {TAU_MARGIN:g} tau_max = {limit[j]:.4g} N m"), count
        r, L = summary.tau - g, limit[:, None]  # g + r / s^2 within [-L, L] at every sample
        stretch = float(np.sqrt(np.max(np.where(r > 0, r / (L - g), -r / (L + g)))))
        if attempt < RETRIES:
            stretch = min(max(stretch, STRETCH), STRETCH_TORQUE)
            t_v, t_s = t_v * stretch, t_s * stretch
            unit = unit * stretch if scaled else unit  # scaled: the model times stay
    j = int(np.argmax(summary.joints["tau_peak"] / limit))
    return joints, t_v, t_s, unit, (
        f"tau_max = robot: {names[j]} peaks at {summary.joints['tau_peak'][j]:.4g} N m above "
        f"{TAU_MARGIN:g} tau_max = {limit[j]:.4g} N m after {RETRIES} stretches of t_s"), count


def _distinct(designs) -> list:
    """The designs with different shapes, in order (a still joint's are all the same)."""
    seen, out = set(), []
    for d in designs:
        key = tuple(round(float(x), 12) for k in ("n", "a", "n_v", "a_v")
                    for x in np.atleast_1d(d.best[k]))
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def choose_dynamic(arm, robot, candidates, t_v: float, t_s: float, objective: str, limit=None,
                   time_unit=None):
    """Choose one design per joint among ``candidates`` (per joint a list of Designs, the first
    the default) by the motion's torques: ``(choice, summary, t, P, evaluations)``; every
    candidate solved with ``time_unit`` (None: 1).

    Coordinate descent from the defaults: for each joint in turn, every candidate with the others
    held, kept when it lowers ``(violation, value)``: ``violation`` = max_i peak |tau_i| / limit_i
    - 1 (0 within ``limit``, or without one), ``value`` the motion figure of ``objective``
    (:data:`_DYNAMIC_VALUE`; 0 for a kinematic objective); at most :data:`SWEEPS` sweeps, stopping
    at a sweep that changes nothing.  Deterministic; ``sum(len(c) - 1) * SWEEPS + 1`` torque
    evaluations at most.  ``summary`` (:func:`pipeline.robot.dynamics.torque_summary`), times ``t`` and
    profiles ``P`` (4, dof, m) are the chosen motion's.
    """
    flat = [c.best for cands in candidates for c in cands]
    start = np.cumsum([0] + [len(c) for c in candidates])
    t, P_all = homotopy_profiles(flat, t_v, t_s, time_unit=time_unit)
    every = 1 if objective == "tau_rate_peak" else t.size  # dtau/dt only where it is the goal
    key_of = _DYNAMIC_VALUE.get(objective)

    def measure(choice):
        P = P_all[:, start[:-1] + np.asarray(choice)]
        s = torque_summary(arm, t, P, robot.tau_max, robot.tau_rate_max, rate_every=every)
        worst = float(np.max(s.joints["tau_peak"] / limit)) if limit is not None else 0.0
        return (max(worst - 1.0, 0.0), s.motion[key_of] if key_of else 0.0), s, P

    choice = [0] * len(candidates)
    best, summary, P = measure(choice)
    n = 1
    for _ in range(SWEEPS):
        changed = False
        for j, cands in enumerate(candidates):
            for k in range(len(cands)):
                if k == choice[j]:
                    continue
                trial = [*choice[:j], k, *choice[j + 1:]]
                key, s, Pk = measure(trial)
                n += 1
                if key < best:
                    choice, best, summary, P, changed = trial, key, s, Pk, True
        if not changed:
            break
    return choice, summary, t, P, n


def _joint_solutions(params, t_v, t_s: float, time_unit=None):
    """The model solved for every joint (dicts of :data:`INPUTS`) at the shared t_v, t_s
    (``t_v``: one time, or ``k`` for ``k`` via poses) and ``time_unit`` (None: 1)."""
    return solve_batch(joint_inputs(params, t_v, t_s, time_unit))


def motion_reference(method: str, params, t_v, t_s: float, *, waypoints=None, time_unit=None,
                     retimed=None, robot=None):
    """``(duration, f(t, order))`` of one of a motion's trajectories (:data:`TRAJECTORIES`),
    ``f`` its profiles (order + 1, dof, m): the homotopy of the joints' model inputs ``params``
    (:func:`homotopy_reference`), Williams' polynomial through ``waypoints`` (``q0, via, final``)
    at the same times, or a retiming ``retimed`` (toppra's, ruckig's result; computed here from
    the ``robot`` when None, as :func:`design_motion` does).  UsageError for another method or
    one without a trusted trajectory (its status)."""
    if method == "homotopy":
        return float(t_s), homotopy_reference(params, t_v, t_s, time_unit)
    if method == "williams":
        return float(t_s), williams_reference(waypoints, t_v, t_s)
    if method not in TRAJECTORIES:
        raise UsageError(f"method = {method!r}: one of {', '.join(TRAJECTORIES)}")
    if retimed is None:
        retimed = _retimed(method, params, t_v, t_s, waypoints, time_unit, robot)
    if not retimed.ok:
        raise UsageError(f"method = {method!r}: no trajectory (status {retimed.status})")
    return float(getattr(retimed, "toppra_duration", retimed.duration)), retimed.evaluate


def _retimed(method, params, t_v, t_s, waypoints, time_unit, robot):
    """toppra's retiming of the motion's path (``toppra``: under |v|, |a|; ``toppra_torque``: and
    the torque limits) or ruckig's motion through the via poses, as :func:`design_motion` and
    :func:`motion_dynamics` compute them."""
    if method == "ruckig":
        q0, via, final = (np.asarray(waypoints[k], float) for k in ("q0", "via", "final"))
        return ruckig_joints(q0, via, final, robot.v_max, robot.a_max, robot.j_max)
    s, Q, dQ = joint_path(params, t_v, t_s, time_unit=time_unit)
    if method == "toppra":
        return retime_joint_path(s, Q, dQ, robot.v_max, robot.a_max)
    from ..baselines.toppra_torque import retime_torque_path  # lazy: toppra imports matplotlib

    if not robot.has_dynamics:
        raise UsageError(f"method = {method!r}: the robot file {robot.name} has no dynamic model")
    arm = arm_model(robot.urdf, robot.joint_names)
    return retime_torque_path(s, Q, dQ, robot.v_max, robot.a_max, arm, robot.tau_max)


def homotopy_reference(params, t_v, t_s: float, time_unit=None):
    """``f(t, order)``: profiles (order + 1, dof, m) of a motion's joints at sorted times ``t``,
    the right limit at t = t_v (at every via time: what a controller applies from there on);
    in seconds with ``time_unit``."""
    b = _joint_solutions(params, t_v, t_s, time_unit)
    K = len(params)
    first = float(np.atleast_1d(t_v)[0])

    def at(t, order=2):
        t = np.asarray(t, dtype=float)
        cut = int(np.searchsorted(t, first, side="left"))
        parts = [(side, tt) for side, tt in (("left", t[:cut]), ("right", t[cut:])) if tt.size]
        return np.concatenate([b.profiles(np.broadcast_to(tt, (K, tt.size)), side, order=order)
                               for side, tt in parts], axis=2)

    return at


def homotopy_profiles(params, t_v, t_s: float, samples: int = DYNAMICS_SAMPLES, time_unit=None):
    """Times (m,) and profiles (4, dof, m) of a motion's joints from their model inputs (dicts
    of :data:`INPUTS`), every via time sampled twice (left and right limits); in seconds with
    ``time_unit`` (None: 1)."""
    b = _joint_solutions(params, t_v, t_s, time_unit)
    t = np.linspace(0.0, t_s, samples)
    sides = via_sides(t, t_v)
    K = len(params)
    P = np.concatenate([b.profiles(np.broadcast_to(tt, (K, tt.size)), side, order=3)
                        for side, tt in sides], axis=2)
    return np.concatenate([tt for _, tt in sides]), P


def williams_profiles(waypoints, t_v: float, t_s: float, samples: int = DYNAMICS_SAMPLES):
    """Williams' polynomial per joint (``q0``, ``via``, ``final`` arrays) at the shared t_v, t_s:
    times (m,) and profiles (4, dof, m)."""
    t = np.linspace(0.0, t_s, samples)
    return t, williams_reference(waypoints, t_v, t_s)(t, order=3)


def williams_reference(waypoints, t_v, t_s: float):
    """``f(t, order)``: Williams' polynomial per joint at the shared t_v, t_s, (order + 1, dof, m);
    through ``k`` via poses (``via`` (k, dof)) the degree 5 + k one."""
    q0, via, final = (np.asarray(waypoints[k], float) for k in ("q0", "via", "final"))
    if via.ndim == 2:
        c, center = williams_through(q0, via.T, final, np.broadcast_to(t_v, via.T.shape), t_s)
    else:
        c, center = williams_coefficients(q0, via, final, t_v, t_s), np.zeros(q0.shape)

    def at(t, order=2):
        t = np.asarray(t, dtype=float)
        return polynomial_profile(c, np.broadcast_to(t, (c.shape[0], t.size)) - center[:, None]
                                  )[: order + 1]

    return at


def retimed_profiles(result):
    """A toppra retiming (:class:`~pipeline.baselines.toppra_joints.JointRetimeResult`) sampled
    9 times a grid segment, ends included: times (m,) and profiles (4, dof, m). A segment's end
    and the next one's start share their time: the acceleration jumps there."""
    motion = result._motion  # toppra's grid segments (no public accessor yet)
    seg_t, seg_dt = motion.seg_t, motion.seg_dt
    frac = np.linspace(0.0, 1.0, 9)
    end = np.append(seg_t[1:], seg_t[-1] + seg_dt[-1])  # equal to the next start, exactly
    t = motion.core_t0 + motion.tau * (seg_t[:, None] + (end - seg_t)[:, None] * frac)
    P = segment_profiles(motion)
    return t.ravel(), P.reshape(P.shape[0], P.shape[1], -1)


def motion_dynamics(m: MotionDesign, robot, waypoints, path=None) -> MotionDesign:
    """Joint torques of every trajectory of a designed motion (:data:`DYNAMICS_METHODS`) and the
    torque-limited retiming of its path; fills ``m.dynamics`` (method -> TorqueSummary, missing
    where that trajectory failed) and its sample times ``m.torque_times``, ``m.toppra_torque``,
    ``m.dynamics_status`` and its cost.

    Never raises: a missing or bad dynamic model is ``dynamics_status = "error: ..."``.
    """
    from ..baselines.toppra_torque import retime_torque_path  # lazy: toppra imports matplotlib

    t0 = time.perf_counter()
    try:
        arm = arm_model(robot.urdf, robot.joint_names)
    except RobotError as e:
        m.dynamics_status = f"error: {one_line(e)}"
        return m
    s, Q, dQ = path if path is not None else joint_path([d.best for d in m.joints], m.t_v, m.t_s,
                                                        time_unit=m.time_unit)
    m.toppra_torque = retime_torque_path(s, Q, dQ, robot.v_max, robot.a_max, arm, robot.tau_max)
    designs = [d.best for d in m.joints]
    trajectories = {"homotopy": homotopy_profiles(designs, m.t_v, m.t_s, time_unit=m.time_unit),
                    "williams": williams_profiles(waypoints, m.t_v, m.t_s)}
    # the smooth trajectories at any time, for their torque peaks between the samples
    profiles = {"homotopy": homotopy_reference(designs, m.t_v, m.t_s, m.time_unit),
                "williams": williams_reference(waypoints, m.t_v, m.t_s)}
    for name, r in (("toppra", m.toppra), ("toppra_torque", m.toppra_torque)):
        if r is not None and r._motion is not None and r.toppra_duration > 0:
            trajectories[name] = retimed_profiles(r)
    if m.ruckig is not None and m.ruckig.ok:  # C2: no sample twice
        t = np.unique(np.append(np.linspace(0.0, m.ruckig.duration, DYNAMICS_SAMPLES), m.ruckig.via_time))
        trajectories["ruckig"] = (t, m.ruckig.evaluate(t, order=3))
        profiles["ruckig"] = m.ruckig.evaluate
    m.dynamics = {name: torque_summary(arm, t, P, robot.tau_max, robot.tau_rate_max,
                                       rate_every=RATE_EVERY if name.startswith("toppra") else 1,
                                       profile=(lambda tt, f=profiles[name]: f(tt, order=3))
                                       if name in profiles else None)
                  for name, (t, P) in trajectories.items()}
    m.torque_times = {name: t for name, (t, _) in trajectories.items()}
    m.dynamics_status = "ok"
    m.dynamics_seconds = time.perf_counter() - t0
    if robot.has_control:
        references = {"homotopy": (m.t_s, homotopy_reference([d.best for d in m.joints], m.t_v, m.t_s,
                                                             m.time_unit)),
                      "williams": (m.t_s, williams_reference(waypoints, m.t_v, m.t_s))}
        for name in ("toppra", "toppra_torque"):
            if name in trajectories:
                r = getattr(m, name)
                references[name] = (r.toppra_duration, r.evaluate)
        if "ruckig" in trajectories:
            references["ruckig"] = (m.ruckig.duration, m.ruckig.evaluate)
        motion_tracking(m, robot, arm, references)
    return m


def motion_tracking(m: MotionDesign, robot, arm, references, *, rate: float = RATE,
                    substeps: int = SUBSTEPS) -> MotionDesign:
    """Track every trajectory of a motion under the robot file's computed-torque controller
    (:func:`pipeline.robot.simulation.track_many`: all side by side, saturated at tau_max) at the
    control ``rate`` (Hz, default 1 kHz), the plant by ``substeps`` RK4 steps a control period;
    fills ``m.tracking`` (method -> Tracking), ``m.tracking_status`` and ``m.tracking_seconds``
    (all methods).

    ``references`` maps a method to ``(duration, f)``, ``f(t, order)`` its profiles
    (order + 1, dof, m), the right limit at an acceleration jump.
    """
    t0 = time.perf_counter()
    grids = [time_grid(T, rate) for T, _ in references.values()]
    runs = [(t, f(t, order=2)) for t, (_, f) in zip(grids, references.values(), strict=True)]
    m.tracking = dict(zip(references, track_many(arm, runs, robot.kp, robot.kd, robot.tau_max,
                                                 substeps=substeps), strict=True))
    m.tracking_status = "ok"
    m.tracking_seconds = time.perf_counter() - t0
    return m
