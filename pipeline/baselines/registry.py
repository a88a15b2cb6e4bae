"""What a baseline is: one entry per method the homotopy is compared with.

Every name the pipeline shows for a method (the study's ``[baselines]`` key, the prefix of its
results columns, the legend of the report and the colour in the recordings and figures) comes
from here, and so does how it runs on a case (:class:`~pipeline.baselines.case.BaselineCase` ->
:class:`~pipeline.baselines.result.BaselineResult`) and which result columns it adds.  Adding a
baseline is one module in this package (its algorithm and its ``run`` function) and one entry
below.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..core.metrics import METRICS
from ..errors import one_line
from .case import BaselineCase
from .fixed_time import (
    own_ratio,
    run_least_acceleration,
    run_least_jerk,
    run_least_velocity,
    run_min_jerk,
)
from .jerk_waypoints import run_ruckig, run_ruckig_stop, run_ruckig_velocity
from .optimum import run_optimal_path
from .result import BaselineResult
from .williams import run_williams

__all__ = ["Method", "HOMOTOPY", "BASELINES", "METHODS", "method", "color", "title"]


def _on_first_call(module: str, function: str) -> Callable:
    """``module.function`` imported when first called: toppra's modules import scipy (~0.6 s),
    and the registry is imported for names and colours alone (study, report, recordings)."""
    def run(*args):
        return getattr(importlib.import_module(module, __package__), function)(*args)

    run.__name__ = run.__qualname__ = function
    return run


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
    run : callable or None
        ``run(case) -> BaselineResult`` on one case; not called on a case without limits or
        homotopy trajectory (``case.skip``), and whatever it raises is an ``"error: ..."`` status.
    run_batch : callable or None
        ``run_batch(cases) -> [BaselineResult]`` on a group at once (vectorized), instead of
        ``run``; runs on every case.
    columns : tuple of str
        The method's extra result columns in order, by suffix (``gridpoints`` ->
        ``<name>_gridpoints``), filled from ``BaselineResult.extras`` (floats, or strings).
    ratio : callable or None
        ``ratio(result) -> float``: the method's own ``<name>_ratio`` of a trusted result (the
        fixed-time baselines: the homotopy's peak over the bound); None: ``t_s / duration``.
    """

    name: str
    title: str
    color: tuple[int, int, int]
    profile: bool = True
    description: str = ""
    run: Callable[[BaselineCase], BaselineResult] | None = None
    run_batch: Callable[[Sequence[BaselineCase]], list[BaselineResult]] | None = None
    columns: tuple[str, ...] = ()
    ratio: Callable[[BaselineResult], float] | None = None

    def result_columns(self) -> list[str]:
        """The method's columns in a results table, in order: duration, ratio, status, its
        :attr:`columns` and, for a profile, its trajectory metrics (``<name>_v_peak`` ...)."""
        n = self.name
        return [f"{n}_duration", f"{n}_ratio", f"{n}_status", *(f"{n}_{c}" for c in self.columns),
                *(f"{n}_{m}" for m in METRICS if self.profile)]

    def results(self, cases: Sequence[BaselineCase]) -> list[BaselineResult]:
        """The method on every case of a group (any number of via points); never raises."""
        if self.run_batch is not None:
            return self.run_batch(cases)
        return [self._run_one(c) for c in cases]

    def _run_one(self, case: BaselineCase) -> BaselineResult:
        if case.skip:
            return BaselineResult(status=case.skip)
        try:
            return self.run(case)
        except Exception as err:  # a baseline failure is a status on its row, never fatal
            return BaselineResult(status=f"error: {one_line(err)}")


#: toppra's own result columns: gridpoints used, wall time, excess over the exact optimum of its
#: path (relative), refinement passes.
_TOPPRA_COLUMNS = ("gridpoints", "solve_time", "excess", "passes")

HOMOTOPY = Method("homotopy", "IOSTV-HF (homotopy)", (31, 119, 180),
                  description="the article's method with the case's shapes (closed form or "
                              "the article's iteration)")

#: The ruckig variants (:mod:`pipeline.baselines.jerk`) differ in what is free at the via point.
_RUCKIG = ("ruckig's jerk-limited time-optimal motion through the waypoints under |v|, |a|, |j| "
           "(no |j| without j_max), one leg between consecutive waypoints; free at the via point "
           "(at each): ")
_RUCKIG_COLUMNS = ("solve_time", "via_velocity", "via_acceleration")  # the via state: k = 1 only

#: The fixed-time bounds (:mod:`pipeline.baselines.fixed_time`): their result columns and the
#: start of their descriptions.
_FIXED_COLUMNS = ("bound", "gap", "solve_time", "end_condition", "note")
_FIXED = ("the certified least possible peak (LP and its dual, relative gap <= 1e-3: status ok, "
          "refined, or inaccurate: no value) over motions through the waypoints at the case's "
          "times, at rest at t = 0 and meeting the homotopy's end conditions (end_condition), of the ")

#: The baselines, in legend order.
BASELINES: dict[str, Method] = {m.name: m for m in (
    Method("williams", "Williams 6th-order polynomial", (255, 127, 14),
           description="Williams 2013: one sixth-order polynomial through the waypoints at the "
                       "same times, at rest at both ends (the article's eq. 27; degree 5 + k "
                       "through k via points)",
           run_batch=run_williams),
    Method("toppra_path", "TOPP-RA, same path", (44, 160, 44),
           description="toppra's time-optimal retiming of the homotopy's own path under its "
                       "peak |v|, |a|, certified against the exact optimum of the same path to "
                       "0.5 % (status ok, refined, or inaccurate: no ratio)",
           run=_on_first_call(".toppra_path", "run_toppra_path"), columns=_TOPPRA_COLUMNS),
    Method("toppra_waypoints", "TOPP-RA, through the waypoints", (214, 39, 40),
           description="toppra's time-optimal retiming of a clamped spline through the waypoints, "
                       "certified against the exact optimum along that spline to 0.5 %",
           run=_on_first_call(".toppra_path", "run_toppra_waypoints"), columns=_TOPPRA_COLUMNS),
    Method("optimal_path", "exact time-optimal on the path", (140, 86, 75), profile=False,
           description="the exact 1-DOF time-optimal duration along the homotopy's path "
                       "(a duration only)",
           run=run_optimal_path),
    Method("ruckig", "Ruckig, jerk-limited", (148, 103, 189),
           description=_RUCKIG + "velocity and acceleration (the optimal via state)",
           run=run_ruckig, columns=_RUCKIG_COLUMNS),
    Method("ruckig_velocity", "Ruckig, via velocity only", (0, 0, 255),
           description=_RUCKIG + "the velocity only (acceleration 0)",
           run=run_ruckig_velocity, columns=_RUCKIG_COLUMNS),
    Method("ruckig_stop", "Ruckig, stop at the via point", (227, 119, 194),
           description=_RUCKIG + "nothing (a stop: v = a = 0)",
           run=run_ruckig_stop, columns=_RUCKIG_COLUMNS),
    Method("least_velocity", "least peak |v| at these times", (23, 190, 207),
           description=_FIXED + "velocity (any motion through the positions; closed form); "
                       "ratio = the homotopy's v_peak / bound",
           run_batch=run_least_velocity, columns=_FIXED_COLUMNS, ratio=own_ratio),
    Method("least_acceleration", "least peak |a| at these times", (188, 189, 34),
           description=_FIXED + "acceleration over motions with continuous velocity; ratio = "
                       "the homotopy's a_peak / bound (inf where its velocity jumps)",
           run_batch=run_least_acceleration, columns=_FIXED_COLUMNS, ratio=own_ratio),
    Method("least_jerk", "least peak |j| at these times", (105, 0, 255),
           description=_FIXED + "jerk over motions with continuous velocity and acceleration; "
                       "ratio = the homotopy's j_peak / bound (inf where its acceleration jumps)",
           run_batch=run_least_jerk, columns=_FIXED_COLUMNS, ratio=own_ratio),
    Method("min_jerk", "minimum-jerk spline", (255, 215, 0),
           description="the motion of least integral of j^2 through the waypoints at the same "
                       "times, at rest at both ends (Flash & Hogan 1985; a C4 piecewise quintic, "
                       "one linear solve); ratio = the homotopy's int j^2 / the spline's (inf "
                       "where its acceleration jumps)",
           run_batch=run_min_jerk, columns=("cost", "solve_time", "note"), ratio=own_ratio),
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
