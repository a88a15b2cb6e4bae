"""Opening the recordings: the viewer commands for this run's Rerun files."""

from __future__ import annotations

import shlex

from ...rundir import RECORDINGS
from ..blocks import Code, Section, Text
from ..run import OK_STATUS, Run, figure_cases, view_cmd


def section(run: Run) -> Section | None:
    if not run.recordings:
        return None
    skipped = run.df["status"].eq("invalid")  # outside the domain: not solved, not recorded
    df = run.df[~skipped]
    if df.empty:
        return None
    not_ok = '["exact", "converged", "invalid"]' if skipped.any() else '["exact", "converged"]'
    first = figure_cases(df) if run.kind == "paper" else df
    case = str((first if not first.empty else df)["case_id"].iloc[0])
    lines = [
        "# every case (all chunk files pool into one recording)",
        view_cmd(run),
        "# one case",
        view_cmd(run, f"--case {case}"),
        "# the 20 cases with the least overshoot (any results column; COLUMN:max for largest)",
        view_cmd(run, "--best overshoot --limit 20"),
    ]
    if (~df["status"].isin(OK_STATUS)).any():
        lines += ["# the cases that did not solve",
                  view_cmd(run, "--query " + shlex.quote(f"status not in {not_ok}"))]
    lines += [
        "# on a machine without a display: serve the web viewer",
        view_cmd(run, "--web"),
        "# or the Rerun viewer directly",
        f"rerun {shlex.quote(str(run.path / RECORDINGS))}/*.rrd",
    ]
    text = Text(f"{len(run.recordings)} recording file(s) in `{run.path / RECORDINGS}`, one per "
                "chunk, with one recording id: the viewer shows them as one recording. "
                "`--case`, `--query` and `--best` write the chosen cases to a small file under "
                "`views/` first.")
    return Section("Opening the recordings", "recordings", [text, Code("\n".join(lines))])
