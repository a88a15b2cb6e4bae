"""Failures: the cases that did not solve and the baselines that produced no trajectory."""

from __future__ import annotations

import pandas as pd

from ...baselines.result import TRUSTED
from ...study.vias import via_count
from ..blocks import Section, Table, Text, cells, short
from ..run import OK_STATUS, Run, rate_columns, varying_inputs

#: Failed cases listed at most (the rest are counted).
MAX_FAILURE_ROWS = 200


def section(run: Run) -> Section | None:
    df = run.df
    bad = df[~df["status"].isin(OK_STATUS)]
    blocks: list = []
    if not bad.empty:
        ids = ["case_id", "label"] if df["label"].ne("").any() else ["case_id"]
        cols = list(dict.fromkeys([*ids, "method", "status",
                                   *(c for c in (*rate_columns(df), "iterations") if c in df),
                                   "message",
                                   *varying_inputs(df)]))
        cols = [c for c in cols if c in df]
        shown = bad.head(MAX_FAILURE_ROWS)
        blocks.append(Text(f"**{len(bad)} of {len(df)} cases** are neither exact nor converged."
                           + (f" The first {MAX_FAILURE_ROWS} are listed; {len(bad) - len(shown)} "
                              "more are in `results.parquet`." if len(bad) > len(shown) else "")))
        t = shown[cols].copy()
        if "message" in t:
            t["message"] = t["message"].fillna("").map(lambda s: short(s, 160))
        blocks.append(Table(cells(t), "Cases that did not solve"))
        n_invalid = int(bad["status"].eq("invalid").sum())
        if n_invalid:
            blocks.append(Text(f"`invalid`: {n_invalid} case{'s' * (n_invalid != 1)} outside the "
                               "model's domain, kept as rows and not solved (`[grid] invalid = "
                               '"skip"` or `run --invalid skip`); the message says why.'))
        if bad["status"].eq("diverged").any():
            blocks.append(Text("`diverged`: r > 1, the article's iteration (9) moves away from "
                               "S_v*; the closed form solves these inputs." if not via_count(df.columns)
                               else "`diverged`: a rate r_j >= 1, the iteration moves away from "
                               "the exact S_j; the closed form solves these inputs."))
    bt = _baseline_failures(run)
    if bt is not None:
        blocks.append(Table(bt, "Baselines that did not produce a trajectory (grouped by status)"))
    if not blocks:
        return None
    return Section("Failures", "failures", blocks)


def _baseline_failures(run: Run) -> pd.DataFrame | None:
    rows = []
    for b in run.baselines:
        s = run.df[f"{b}_status"].fillna("").astype(str)
        bad = ~(s.isin(TRUSTED) | s.eq("") | s.str.startswith("n/a"))
        for status, group in run.df[bad].groupby(s[bad], sort=True):
            ex = ", ".join(group["case_id"].head(3))
            rows.append([b, short(status, 160), str(len(group)), ex])
    if not rows:
        return None
    return pd.DataFrame(rows, columns=["baseline", "status", "cases", "example case ids"])
