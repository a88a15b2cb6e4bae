"""Limits-first runs: the shortest duration of every method under the same joint limits."""

from __future__ import annotations

from ...baselines.registry import BASELINES
from ..blocks import Section, Table, Text, cells
from ..run import Run, varying_inputs

LIMIT_COLUMNS = ("v_max", "a_max", "j_max")


def section(run: Run) -> Section:
    df = run.df
    methods = [("homotopy (shortest t_s)", "t_s")] + [
        (name, f"{name}_duration") for name in BASELINES if f"{name}_duration" in df]
    limit_cols = [c for c in LIMIT_COLUMNS if c in df]
    cols = ["case_id", *[c for c in varying_inputs(df) if c not in limit_cols], *limit_cols,
            "limits_status"]
    table = df[[c for c in dict.fromkeys(cols) if c in df]].copy()
    for label, col in methods:
        table[f"{label} (s)"] = df[col]
    blocks = [Text("Joint limits were given instead of a duration: the homotopy's t_s is the "
                   "shortest (t_v / t_s fixed, found on a grid of scales and refined by bisection) "
                   "that respects them; Williams' polynomial is stretched to its own shortest "
                   "feasible duration (closed form); toppra, the exact optimum and ruckig use the "
                   "same limits (ruckig: no jerk limit when j_max is absent)."),
              Table(cells(table), "Shortest durations under the limits")]
    return Section("Limits-first durations", "limits", blocks)
