"""Multi-joint motions: a design per joint, shared ``t_v`` and ``t_s``, the slowest joint first.

Each joint ``j`` has its own waypoints ``q0_j -> via_j -> final_j`` and its own limits (a
:class:`pipeline.robots.Robot`); all joints share ``t_v`` and ``t_s`` so they pass the via pose
together.  With ``minimize = "t_s"`` every moving joint's shortest feasible ``t_s`` is designed
(:func:`pipeline.design.design`, ``t_v / t_s`` fixed), the slowest joint sets the motion's
``t_s`` and every other joint is designed again at that ``t_s`` for the lowest peak jerk under its
limits (if some joint cannot meet its goals there, ``t_s`` is stretched by :data:`STRETCH`
and all joints designed again: feasibility in ``t_s`` need not be monotone, the method is not
time-unit invariant).  Otherwise each joint is designed at the given times with the study's
objective.  The baseline is toppra's multi-DOF time-optimal retiming of the same joint-space path
under the same per-joint |v|, |a| limits (:func:`pipeline.baselines.toppra_joints.retime_joint_path`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..baselines.toppra_joints import joint_lower_bound, retime_joint_path
from ..paths import joint_path
from .evaluation import evaluate_one
from .goals import Goals
from .result import Design
from .search import design

__all__ = ["MotionDesign", "design_motion", "STRETCH", "RETRIES"]

#: With minimize = "t_s": when a joint cannot be designed at the slowest joint's t_s, every
#: joint is designed again at STRETCH times that t_s, at most RETRIES times.
STRETCH = 1.05
RETRIES = 10


@dataclass
class MotionDesign:
    """Designs of every joint of one motion.

    Attributes
    ----------
    t_v, t_s : float
        The shared times.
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
    """

    t_v: float
    t_s: float
    joints: list
    slowest: int | None
    status: str
    message: str
    toppra: object = None
    lower_bound: float = math.nan


def _still(problem) -> bool:
    return problem["q0"] == problem["via"] == problem["final"]


def _constant(problem, goals) -> Design:
    """A joint that does not move: any valid shape gives the constant trajectory."""
    best = {**problem, "n": 2.0, "a": 0.0, "n_v": 2.0, "a_v": 0.0}
    return Design("optimal", "", best, evaluate_one(best, goals)[0], goals=goals)


def design_motion(waypoints, t_v: float, t_s: float, robot, *, continuity="C0", rest="none",
                  no_overshoot=False, minimize="j_peak", names=None, **search) -> MotionDesign:
    """Design every joint of a motion through a via pose.

    Parameters
    ----------
    waypoints : dict of str to array_like, shape (dof,)
        ``q0``, ``via`` and ``final`` per joint.
    t_v, t_s : float
        Shared times (with ``minimize = "t_s"``: the initial guess; ``t_v / t_s`` is kept).
    robot : pipeline.robots.Robot
        Each joint's limits and position range (hard goals of its design).
    continuity, rest, no_overshoot, minimize :
        The shared goals (:class:`pipeline.design.Goals`).
    names : sequence of str, optional
        Joint names for messages (default: the robot's).
    **search
        Passed to :func:`pipeline.design.design` (seed, population, generations).
    """
    names = list(names or robot.joint_names)
    dof = robot.dof
    problems = [{"q0": float(waypoints["q0"][j]), "via": float(waypoints["via"][j]),
                 "final": float(waypoints["final"][j]), "t_v": float(t_v), "t_s": float(t_s)}
                for j in range(dof)]
    joint_goals = [Goals(continuity=continuity, rest=rest, no_overshoot=no_overshoot,
                         minimize=minimize, v_max=float(robot.v_max[j]),
                         a_max=float(robot.a_max[j]), j_max=float(robot.j_max[j]),
                         q_min=float(robot.q_min[j]), q_max=float(robot.q_max[j]))
                   for j in range(dof)]

    def one(j, at_t_v, at_t_s, g):
        p = {**problems[j], "t_v": at_t_v, "t_s": at_t_s}
        return _constant(p, g) if _still(p) else design(p, g, **search)

    slowest = None
    if minimize == "t_s":
        first = [one(j, t_v, t_s, joint_goals[j]) for j in range(dof)]
        moving = [j for j in range(dof) if not _still(problems[j])]
        slowest = max(moving, key=lambda j: first[j].best["t_s"]) if moving else 0
        T = first[slowest].best["t_s"] if moving else float(t_s)
        fixed = [replace(g, minimize="j_peak") for g in joint_goals]
        joints = [first[j] if j == slowest else one(j, T * t_v / t_s, T, fixed[j])
                  for j in range(dof)]
        for _ in range(RETRIES):  # feasibility in t_s need not be monotone: stretch and retry
            if all(d.status == "optimal" for d in joints):
                break
            T *= STRETCH
            joints = [one(j, T * t_v / t_s, T, fixed[j]) for j in range(dof)]
        Tv = T * t_v / t_s
    else:
        T, Tv = float(t_s), float(t_v)
        joints = [one(j, Tv, T, joint_goals[j]) for j in range(dof)]
    bad = [f"{names[j]}: {d.message or d.status}" for j, d in enumerate(joints)
           if d.status != "optimal"]
    out = MotionDesign(t_v=Tv, t_s=T, joints=joints, slowest=slowest,
                       status="infeasible" if bad else "optimal", message="; ".join(bad))
    s, Q, dQ = joint_path([d.best for d in joints], Tv, T)
    out.lower_bound = joint_lower_bound(s, Q, dQ, robot.v_max, robot.a_max)
    out.toppra = retime_joint_path(s, Q, dQ, robot.v_max, robot.a_max)
    return out
