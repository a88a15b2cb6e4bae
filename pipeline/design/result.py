"""What a design returns: :class:`Design`, and the message that says why it is infeasible."""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from .goals import Goals

__all__ = ["Design", "violation_message"]


@dataclass
class Design:
    """Designs for one problem.

    Attributes
    ----------
    status : {"optimal", "infeasible"}
        ``"infeasible"``: some goal cannot be met; ``best`` is the closest trade-off found.
    message : str
        What is violated, by how much (empty when optimal).
    best : dict
        Model inputs of the best design (for a front: the front's point that minimises the
        first objective).
    values : dict
        Objectives and metrics of ``best`` (re-evaluated with full sampling).
    front : pandas.DataFrame or None
        Non-dominated designs (model inputs, objectives, violation), sorted by the first
        objective; None for a single objective.
    evaluations, seconds : int, float
    goals : Goals
        The goals searched (after relaxing an unattainable continuity or rest rule).
    """

    status: str
    message: str
    best: dict
    values: dict
    front: pd.DataFrame | None = None
    evaluations: int = 0
    seconds: float = 0.0
    goals: Goals = field(default_factory=Goals)


#: The measured value each limit or range constraint is compared with.
_MEASURE = {"v_max": "v_peak", "a_max": "a_peak", "j_max": "j_peak", "q_min": "q_min",
            "q_max": "q_max"}


def violation_message(G_row, names, values, goals, notes) -> str:
    """The relaxed rules (``notes``) and each violated constraint of one design, by how much.

    ``G_row`` is its constraint row, ``names`` the columns
    (:func:`pipeline.design.evaluation.constraint_names`), ``values`` its measured values."""
    parts = list(notes)
    for name, g in zip(names, G_row, strict=True):
        if g <= 0:
            continue
        if name == "trajectory":
            parts.append("no candidate gives a finite trajectory through the via point")
        elif name == "overshoot":
            parts.append(f"no overshoot: {values['overshoot']:.9g} left at the closest design")
        else:
            what = "reaches" if name.startswith("q_") else "peak"
            parts.append(f"{name} = {getattr(goals, name):g}: {what} {values[_MEASURE[name]]:.9g} "
                         "at the closest design")
    return "; ".join(parts)
