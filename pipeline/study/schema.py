"""What a study file may hold and what its case table is made of: keys, defaults, columns.

The model inputs (:data:`pipeline.core.domain.INPUTS`), the baselines
(:data:`pipeline.baselines.registry.BASELINES`) and the solver methods
(:data:`pipeline.core.solvers.METHODS`) have their own homes; this module names the rest.
"""

from __future__ import annotations

import math

from ..baselines.registry import BASELINES as _REGISTRY
from ..core.domain import INPUTS, SHAPES

__all__ = ["TOP_KEYS", "INPUT_KEYS", "REQUIRED", "RULE_ORDER", "SOLVER_KEYS", "SOLVER_DEFAULTS",
           "SAMPLES_DEFAULT", "MAX_ITER", "MAX_SAMPLES", "BASELINES", "LIMIT_KEYS", "RANGE_KEYS",
           "REPORT_KEYS", "DESIGN_DEFAULTS", "DESIGN_AXES", "DESIGN_LATER", "DESIGN_COLUMNS",
           "JOINT_KEYS", "TIME_UNIT", "COLUMNS", "MAX_CASES", "GRID_KEYS", "GRID_DEFAULTS",
           "INVALID_CHOICES", "INVALID"]

TOP_KEYS = ("name", "description", "kind", "inputs", "via_points", "zip", "solver", "sampling",
            "baselines", "limits", "design", "robot", "joints", "report", "grid")
#: ``[report]`` keys: what the report shows beyond what it picks itself.
REPORT_KEYS = ("cases",)
#: The input that sets the model's time unit (seconds per model time unit, docs/model.md "15. Time
#: scale"): a number > 0, an axis or a zip entry like the model inputs; 1 (the article) by default.
TIME_UNIT = "time_unit"
#: ``[inputs]`` and ``[zip.<group>]`` keys: the model inputs, a free-text label and the time unit.
INPUT_KEYS = (*INPUTS, "label", TIME_UNIT)
#: Inputs every study gives (the end term); the via term is required when via is given.
REQUIRED = ("q0", "final", "t_s", "n", "a")
#: The shapes in alphabetical order: the order of the ``*_rule`` columns and of the messages
#: that name several shapes.
RULE_ORDER = tuple(sorted(SHAPES))
SOLVER_KEYS = ("method", "tol", "max_iter", "s_v0")
SOLVER_DEFAULTS = {"method": "closed-form", "tol": 1e-12, "max_iter": 100_000, "s_v0": "via"}
SAMPLES_DEFAULT = 201
#: Largest ``[solver] max_iter`` and ``[sampling] samples`` (int64 columns; a recorded profile
#: of 100,000 samples is 0.8 MB per derivative and case).
MAX_ITER, MAX_SAMPLES = 10**9, 100_000
#: ``[baselines]`` keys, in legend order.
BASELINES = tuple(_REGISTRY)
LIMIT_KEYS = ("v_max", "a_max", "j_max")
RANGE_KEYS = ("start", "stop", "num", "log")
#: ``[design]`` keys (:class:`pipeline.design.Goals` and search options) and their defaults;
#: the first seven may be lists (axes).  Cases carry them as ``design_<key>`` columns.
DESIGN_DEFAULTS = {
    "continuity": "C0", "rest": "none", "no_overshoot": False, "minimize": "j_peak",
    "v_max": math.nan, "a_max": math.nan, "j_max": math.nan, "pareto": "", "front_size": 100,
    "population": 15, "generations": 100, "seed": 0, "tau_max": "none", "time_unit": "none",
}
DESIGN_AXES = ("continuity", "rest", "no_overshoot", "minimize", "v_max", "a_max", "j_max",
               "tau_max", "time_unit")
#: ``[design]`` keys newer than the case ids: in a case's id only where they differ from their
#: default, so that the ids of earlier studies stay what they were.
DESIGN_LATER = ("tau_max", "time_unit")
DESIGN_COLUMNS = tuple(f"design_{k}" for k in DESIGN_DEFAULTS)
#: ``[joints]`` keys of a robot study: one position per joint.
JOINT_KEYS = ("q0", "via", "final")
#: Columns of :meth:`pipeline.study.Study.cases`, in order (``series``: the case's short name
#: within its study, :mod:`pipeline.study.series`).
COLUMNS = (
    "case_id", "label", "series", *INPUTS, TIME_UNIT, *(f"{k}_rule" for k in RULE_ORDER),
    "method", "tol", "max_iter", "s_v0", "samples", *LIMIT_KEYS,
)
#: ``[grid]`` keys and their defaults: ``invalid`` says what a case outside the model's domain
#: (or whose rule cannot be met) does to the grid: ``"refuse"`` the whole study (one line per
#: key, nothing run), ``"skip"`` that case alone (a row with status ``invalid`` and the message;
#: the others run).  ``python -m pipeline run --invalid`` overrides it.
GRID_KEYS = ("invalid",)
GRID_DEFAULTS = {"invalid": "refuse"}
INVALID_CHOICES = ("refuse", "skip")
#: The column of :meth:`pipeline.study.Study.cases` (only in a skipping study with such cases)
#: that holds why a case is outside the domain ("" for the others), and their results' status.
INVALID = "invalid"
#: Largest grid a study may expand to.
MAX_CASES = 10_000_000
