"""Automatic shape design: ``(n, a, n_v, a_v)`` found for stated goals, Pareto fronts, and
multi-joint motions.

The article leaves the shape parameters to the user ("there is not an existing method to obtain
the best parameters").  Here a user states :class:`Goals` and the search does the rest:

- goals that fix parameters exactly use the closed forms of ``docs/model.md``
  (:mod:`pipeline.core.shapes`): C1 at ``t_v`` sets ``a_v = t_v - log_{n_v} t_v``, C2 sets
  ``(n_v, a_v)``, rest at ``t_s`` sets ``a`` (``rest = "v"``) or ``(n, a)`` (``rest = "va"``);
- the remaining parameters are searched in coordinates where every candidate is pole-free
  (:mod:`~pipeline.design.space`); with ``minimize = "t_s"`` the durations are searched too
  (``t_v / t_s`` fixed);
- candidates are solved and measured in batches (:mod:`~pipeline.design.evaluation`);
- one objective: differential evolution then a compass-search polish
  (:mod:`~pipeline.design.search`); two or three objectives: NSGA-II, the front filtered with
  :func:`non_dominated` (:mod:`~pipeline.design.front`);
- ``k`` via points: ``via`` and ``t_v`` as sequences, a continuity goal per term (at every via
  time), every term's shape searched (:mod:`~pipeline.design.vias`, docs/model.md "13.y");
- a robot's motion: a design per joint with shared times, through one via pose or ``k``
  (:mod:`~pipeline.design.motion`);
- any time scale: a problem's ``time_unit`` (a number: the model in ``t / time_unit``), or
  ``"scale"`` with ``minimize = "t_s"``: the unit tied to the duration, the shortest motion of a
  shape closed form (:mod:`~pipeline.design.scale`, docs/model.md "15.1");
- the rows design and robot studies add to the results table: :mod:`~pipeline.design.rows`.

Hard constraints are no overshoot and the joint limits; a goal set that cannot be met is returned
with ``status = "infeasible"``, what is violated and by how much, and the closest trade-off found
(the least violation), never as a silent best effort.  Continuity rules that cannot hold at the
given times (C1 or C2 need ``t_v / time_unit > 1``, rest needs ``t_s / time_unit > 1``: the method
is not time-unit invariant) are relaxed to the nearest attainable level and reported the same way.
"""

import importlib

from .evaluation import constraint_names, evaluate, evaluate_one
from .front import non_dominated, pareto_front
from .goals import CONTINUITY, OBJECTIVES, REST, Goals, goal_problems
from .result import Design
from .search import design

__all__ = [
    "CONTINUITY",
    "REST",
    "OBJECTIVES",
    "Goals",
    "goal_problems",
    "Design",
    "design",
    "pareto_front",
    "non_dominated",
    "evaluate",
    "evaluate_one",
    "constraint_names",
    "MotionDesign",
    "design_motion",
]


def __getattr__(name: str):
    """``MotionDesign`` and ``design_motion`` are imported on first use: the motion module pulls
    in toppra's multi-DOF retiming and scipy.interpolate (~0.5 s), and study files import this
    package for the goals alone."""
    if name in ("MotionDesign", "design_motion"):
        return getattr(importlib.import_module(".motion", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
