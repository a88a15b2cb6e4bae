"""What a design must satisfy and what it minimises: :class:`Goals` and their checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import DesignError

__all__ = ["CONTINUITY", "REST", "OBJECTIVES", "MOTION_OBJECTIVES", "TAU_MAX", "TAU_MARGIN", "Goals",
           "goal_problems", "motion_goal_problems", "level"]

CONTINUITY = ("C0", "C1", "C2")
REST = ("none", "v", "va")
#: What can be minimised (or traded off in a front): name -> description.
OBJECTIVES = {
    "j_peak": "peak |jerk|",
    "a_peak": "peak |acceleration|",
    "v_peak": "peak |velocity|",
    "da_tv": "|acceleration jump at t_v| (k via points: the largest)",
    "dj_tv": "|jerk jump at t_v| (k via points: the largest)",
    "overshoot": "overshoot beyond the waypoints",
    "ratio": "t_s / T* (T*: exact time-optimal duration along the same path)",
    "t_s": "t_s under the limits (t_v / t_s fixed)",
}
#: What a robot study can minimise besides :data:`OBJECTIVES`: figures of the whole motion's joint
#: torques (:func:`pipeline.robot.dynamics.torque_summary`), which couple all joints.
MOTION_OBJECTIVES = {
    "tau_peak": "worst peak |tau_i| / tau_max_i over the joints",
    "tau_rate_peak": "worst peak |dtau_i/dt| / tau_rate_max_i over the joints",
    "energy": "mechanical energy, integral of |tau . qdot| dt (J)",
}
#: Values of a robot study's ``tau_max`` goal: ``"none"``, or ``"robot"`` (every joint within
#: TAU_MARGIN times the robot file's torque limit, hard).
TAU_MAX = ("none", "robot")
#: ``tau_max = "robot"`` holds |tau_i| <= TAU_MARGIN * tau_max_i: room for what the rigid-body
#: model leaves out (friction, payload, tracking corrections).
TAU_MARGIN = 0.95


@dataclass(frozen=True)
class Goals:
    """What a design must satisfy and what it minimises.

    Attributes
    ----------
    continuity : {"C0", "C1", "C2"} or tuple of them
        Continuity at ``t_v``, at every via time of ``k`` via points (C1, C2 by the closed-form
        rules, per term: docs/model.md, section 13), or one class per via point.
    rest : {"none", "v", "va"}
        At ``t_s``: nothing, zero velocity, zero velocity and acceleration (closed form).
    no_overshoot : bool
        Stay inside the interval spanned by each pair of consecutive waypoints (hard).
    v_max, a_max, j_max : float
        Joint limits (hard); ``inf`` for none.
    q_min, q_max : float
        Joint position range (hard); infinite for none.
    minimize : str
        One of :data:`OBJECTIVES`.
    pareto : tuple of str
        Two or three :data:`OBJECTIVES` for a front instead of one optimum (empty: none).
    """

    continuity: str = "C0"
    rest: str = "none"
    no_overshoot: bool = False
    v_max: float = math.inf
    a_max: float = math.inf
    j_max: float = math.inf
    q_min: float = -math.inf
    q_max: float = math.inf
    minimize: str = "j_peak"
    pareto: tuple = ()

    def __post_init__(self):
        problems = goal_problems(**{f.name: getattr(self, f.name) for f in fields(self)})
        if problems:
            raise DesignError("{}: {}".format(*problems[0]))

    @property
    def limited(self) -> bool:
        return any(math.isfinite(x) for x in (self.v_max, self.a_max, self.j_max))

    @property
    def objectives(self) -> tuple:
        return tuple(self.pareto) if self.pareto else (self.minimize,)

    @property
    def free_times(self) -> bool:
        return "t_s" in self.objectives


def goal_problems(continuity="C0", rest="none", no_overshoot=False, v_max=math.inf,
                  a_max=math.inf, j_max=math.inf, q_min=-math.inf, q_max=math.inf,
                  minimize="j_peak", pareto=()) -> list[tuple[str, str]]:
    """``(goal, message)`` per unknown or inconsistent goal (the fields of :class:`Goals`)."""
    pareto = tuple(pareto)
    objectives = pareto or (minimize,)
    where = "pareto" if pareto else "minimize"
    limited = any(isinstance(x, int | float) and math.isfinite(x) for x in (v_max, a_max, j_max))
    out = []
    classes = continuity if isinstance(continuity, tuple) else (continuity,)
    if not classes or any(c not in CONTINUITY for c in classes):
        out.append(("continuity", f"{continuity!r}: allowed {', '.join(CONTINUITY)} (or a tuple "
                                  "of them, one per via point)"))
    if rest not in REST:
        out.append(("rest", f"{rest!r}: allowed {', '.join(REST)}"))
    for k, v in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max)):
        if not (isinstance(v, int | float) and not isinstance(v, bool) and v > 0):
            out.append((k, f"{v!r}: a number > 0 is required"))
    for k in objectives:
        if k not in OBJECTIVES:
            out.append((where, f"objective {k!r}: allowed {', '.join(OBJECTIVES)}"))
    if pareto and not 2 <= len(pareto) <= 3:
        out.append(("pareto", f"{list(pareto)}: give two or three objectives"))
    if len(set(pareto)) != len(pareto):
        out.append(("pareto", f"{list(pareto)}: an objective is repeated"))
    if not q_min < q_max:
        out.append(("q_min", f"{q_min!r} with q_max = {q_max!r}: needs q_min < q_max"))
    if "t_s" in objectives and not limited:
        out.append((where, 'minimising "t_s" needs a limit (v_max, a_max or j_max): without '
                           "one t_s can shrink without bound"))
    if no_overshoot and "overshoot" in objectives:
        out.append(("no_overshoot", "a hard goal: do not also minimise overshoot"))
    return out


def motion_goal_problems(minimize="j_peak", tau_max="none", robot=None) -> list[tuple[str, str]]:
    """``(goal, message)`` per motion-level goal that cannot hold: a dynamic objective
    (:data:`MOTION_OBJECTIVES`) or ``tau_max = "robot"`` needs a robot with a dynamic model.

    ``robot``: the study's :class:`pipeline.robot.robots.Robot`, or None outside a robot study.
    """
    out = []
    if tau_max not in TAU_MAX:
        out.append(("tau_max", f"{tau_max!r}: allowed {', '.join(map(repr, TAU_MAX))}"))
    needs = [(k, repr(v)) for k, v in (("minimize", minimize), ("tau_max", tau_max))
             if (k == "minimize" and v in MOTION_OBJECTIVES) or (k == "tau_max" and v == "robot")]
    for k, v in needs:
        if robot is None:
            out.append((k, f"{v}: joint torques need a robot study (robot = \"<name>\" with a "
                           "urdf); allowed here: " + (", ".join(OBJECTIVES) if k == "minimize"
                                                      else "'none'")))
        elif not robot.has_dynamics:
            out.append((k, f"{v}: the robot file {robot.name!r} has no dynamic model (add urdf, "
                           "joints.tau_max, joints.tau_rate_max)"))
    return out


def level(name: str) -> int:
    """How many derivatives a continuity (``C0..C2``) or rest (``none, v, va``) rule fixes."""
    return {"C0": 0, "C1": 1, "C2": 2, "none": 0, "v": 1, "va": 2}[name]
