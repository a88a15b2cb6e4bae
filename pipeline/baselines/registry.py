"""What a baseline is: one entry per method the homotopy is compared with.

Every name the pipeline shows for a method (the study's ``[baselines]`` key, the prefix of its
results columns, the legend of the report and the colour in the recordings and figures) comes
from here.  Adding a baseline is one module in this package and one entry below.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Method", "HOMOTOPY", "BASELINES", "METHODS", "method", "color", "title"]


@dataclass(frozen=True)
class Method:
    """A trajectory method shown next to the homotopy.

    Attributes
    ----------
    name : str
        Study key (``[baselines] name = true``) and results-column prefix (``name_duration``).
    title : str
        Legend and report name.
    color : (int, int, int)
        RGB, the same in every recording and figure.
    profile : bool
        Produces a trajectory (profiles, metrics, recordings); False: a duration only.
    description : str
        One sentence for the report: what the method is and under which limits it runs.
    """

    name: str
    title: str
    color: tuple[int, int, int]
    profile: bool = True
    description: str = ""


HOMOTOPY = Method("homotopy", "IOSTV-HF (homotopy)", (31, 119, 180),
                  description="the article's method with the case's shapes (closed form or "
                              "the article's iteration)")

#: The baselines, in legend order.
BASELINES: dict[str, Method] = {m.name: m for m in (
    Method("williams", "Williams 6th-order polynomial", (255, 127, 14),
           description="Williams 2013: one sixth-order polynomial through the waypoints at the "
                       "same times, at rest at both ends (the article's eq. 27)"),
    Method("toppra_path", "TOPP-RA, same path", (44, 160, 44),
           description="toppra's time-optimal retiming of the homotopy's own path under its "
                       "peak |v|, |a|"),
    Method("toppra_waypoints", "TOPP-RA, through the waypoints", (214, 39, 40),
           description="toppra's time-optimal retiming of a spline through the waypoints"),
    Method("optimal_path", "exact time-optimal on the path", (140, 86, 75), profile=False,
           description="the exact 1-DOF time-optimal duration along the homotopy's path "
                       "(a duration only)"),
    Method("ruckig", "Ruckig, jerk-limited", (148, 103, 189),
           description="ruckig's jerk-limited time-optimal motion through the waypoints"),
)}

#: Every method, the homotopy first.
METHODS: dict[str, Method] = {HOMOTOPY.name: HOMOTOPY, **BASELINES}

_OTHER = Method("other", "other", (127, 127, 127))


def method(name: str) -> Method:
    """The entry of a method name (a neutral one for names not registered)."""
    return METHODS.get(name, _OTHER)


def color(name: str) -> tuple[int, int, int]:
    return method(name).color


def title(name: str) -> str:
    m = METHODS.get(name)
    return m.title if m is not None else name
