"""Overview: the run's provenance (study file, commit, packages, timing) and cases by status."""

from __future__ import annotations

from datetime import UTC, datetime

import pandas as pd

from ...baselines.registry import BASELINES, HOMOTOPY
from ...baselines.result import TRUSTED
from ...study.vias import via_count
from ...verdicts import compared_rows, moving_line, row_names, row_word, run_verdict
from ..blocks import Section, Table, Text
from ..run import OK_STATUS, Run

#: Statuses in the order they are listed (others follow in the order of their counts).
STATUS_ORDER = ("exact", "converged", "inaccurate", "diverged", "max-iter", "infeasible", "error",
                "failed", "invalid")


def section(run: Run) -> Section:
    m, df = run.manifest, run.df
    sha = (m.get("study_sha256") or "")[:12]
    versions = ", ".join(f"{k} {v}" for k, v in (m.get("versions") or {}).items())
    workers = m.get("workers")
    prov = [
        ("study file", f"{m.get('study_file') or '–'} (sha256 {sha or '–'})"),
        ("git commit", m.get("git_commit") or "–"),
        ("packages", versions or "–"),
        ("started", m.get("started") or "–"),
        ("finished", m.get("finished") or "–"),
        ("run time", f"{m['seconds']} s" if m.get("seconds") is not None else "–"),
        ("backend", f"{m.get('backend') or '–'}, {workers if workers else '–'} workers"),
        ("cases", f"{len(df)} in {m.get('n_chunks', '–')} chunks of {m.get('chunk_size', '–')}"),
        *_via_rows(df),
        ("run directory", str(run.path)),
    ]
    blocks: list = []
    if m.get("description"):
        blocks.append(Text(str(m["description"])))
    blocks.append(Text(f"Generated {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')} from "
                       f"`{run.path}`."))
    blocks += verdict_blocks(run)
    status = m.get("status")
    if status and status != "complete":
        blocks.append(Text(f"**Warning: the run is {status}**: "
                           f"{len(df)} of {m.get('n_cases', '?')} cases have results."))
    blocks.append(Table(pd.DataFrame(prov, columns=["provenance", "value"]), "Provenance"))
    counts = df["status"].value_counts()
    order = ([s for s in STATUS_ORDER if s in counts]
             + [s for s in counts.index if s not in STATUS_ORDER])
    ct = pd.DataFrame({"status": order, "cases": [str(int(counts[s])) for s in order]})
    classes = ["ok" if s in OK_STATUS else "bad" for s in order]
    blocks.append(Table(ct, "Cases by status", classes))
    if run.baselines:
        blocks.append(_methods_table(run))
    return Section("Overview", "overview", blocks)


def verdict_blocks(run: Run) -> list:
    """The run's verdicts in bold, first thing after the description: where the homotopy is
    worse than a motion through the same waypoints at the same times, by what factor, and
    where it ends moving while the baselines end at rest (:mod:`pipeline.verdicts`)."""
    df = compared_rows(run.df)
    word = row_word(run.kind)
    lines = run_verdict(df, run.baselines, row_names(df), word)
    moving = moving_line(df, [b for b in run.baselines if f"{b}_v_end" in df], word)
    if moving:
        lines.append(moving + ": its end state is not the baselines', so neither are its "
                     "times and peaks")
    return [Text(f"**Verdict: {line[0].upper() + line[1:]}.**") for line in lines]


def _via_rows(df: pd.DataFrame) -> list[tuple[str, str]]:
    """A run of ``k > 1`` via points: how many, and the columns that hold them (none else)."""
    k = via_count(df.columns)
    if not k:
        return []
    last = k - 1
    return [("via points", f"k = {k} a case (docs/model.md, section 13): inputs via_j, t_v_j, "
                           f"n_v_j, a_v_j; results S_v_j, zeta_v_j, r_j, continuity_j "
                           f"(j = 0 .. {last}) and per segment *_seg_s (s = 0 .. {k})")]


def _methods_table(run: Run) -> Table:
    """Each method that ran, in one line: what it is, under which limits, what is free at the
    via point, and on how many cases its duration is trusted (a ratio is shown only there)."""
    rows = [(HOMOTOPY.title, HOMOTOPY.description, "–")]
    for name in run.baselines:
        status = run.df[f"{name}_status"].astype(str)
        trusted = int(status.isin(TRUSTED).sum())
        rows.append((BASELINES[name].title, BASELINES[name].description,
                     f"{trusted} of {len(status)}"))
    return Table(pd.DataFrame(rows, columns=["method", "what it is", "trusted durations"]),
                 "Methods compared (t_s / T is reported only where the duration is trusted: "
                 "status ok or refined)")
