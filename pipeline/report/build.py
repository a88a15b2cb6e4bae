"""Building a run's report: the sections its kind gets, rendered, written atomically."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import matplotlib
import numpy as np

from ..errors import ReportError
from ..rundir import atomic_write, temporary
from .blocks import Figure, Section
from .plots import STYLE
from .render import render_html, render_markdown
from .run import Run, load_run
from .sections import (
    baselines,
    convergence,
    designs,
    failures,
    figures,
    limits,
    overview,
    recordings,
    reproduction,
    results,
    robot,
    sweeps,
)

__all__ = ["KIND_SECTIONS", "DATA_SECTIONS", "COMPARISON", "build_sections", "build_report", "main"]

#: How the homotopy compares with the baselines, case by case and in distribution: every kind
#: whose rows are cases (a design or robot run's rows are designs and joints: their own sections).
COMPARISON = (results.section, sweeps.section, baselines.section)
#: The sections a kind of study gets after the overview, in report order (a robot run holds
#: designs too, but its section is the per-joint one).
KIND_SECTIONS = {
    "paper": (reproduction.section, figures.section, *COMPARISON),
    "limits": (limits.section, *COMPARISON),
    "design": (designs.section,),
    "robot": (robot.section,),
    "cases": COMPARISON,
    "sweep": COMPARISON,
}
#: Sections of every kind, each shown when the run has its data, after the kind's own.
DATA_SECTIONS = (convergence.section, failures.section, recordings.section)


def build_sections(run: Run) -> list[Section]:
    """Every section that applies to the run, in report order."""
    makers = (overview.section, *KIND_SECTIONS.get(run.kind, ()), *DATA_SECTIONS)
    with matplotlib.rc_context(STYLE), np.errstate(invalid="ignore", divide="ignore"):
        parts = [make(run) for make in makers]
    return [s for s in parts if s is not None]


def _title(run: Run) -> str:
    return f"Study report: {run.name}"


def _figures(sections: list[Section]) -> list[Figure]:
    return [b for s in sections for b in s.blocks if isinstance(b, Figure)]


def _write_figures(out: Path, figures: list[Figure]) -> Path:
    """Write the PNGs to a hidden directory, then swap it in for ``figures/``."""
    final = out / "figures"
    tmp, old = temporary(final), temporary(final)
    tmp.mkdir()
    try:
        for f in figures:
            (tmp / f"{f.name}.png").write_bytes(f.png)
        if final.exists():
            os.replace(final, old)
        os.replace(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return final


def build_report(run_dir, out_dir=None) -> dict[str, Path]:
    """Write ``index.html``, ``report.md`` and ``figures/`` for a run directory.

    Parameters
    ----------
    run_dir : path
        ``data/<name>/`` with ``manifest.json`` and ``results.parquet/``.
    out_dir : path, optional
        Output directory (created), default ``run_dir/report``.

    Returns
    -------
    dict of str to Path
        ``"html"``, ``"markdown"``, ``"figures"`` (the directory) and ``"figure:<name>"`` for
        every PNG.

    Raises
    ------
    ReportError
        When the run directory is missing or unreadable (one line).
    """
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else run.path / "report"
    sections = build_sections(run)
    title = _title(run)
    page = render_html(title, sections).encode("utf-8")
    md = render_markdown(title, sections).encode("utf-8")
    out.mkdir(parents=True, exist_ok=True)
    figures = _figures(sections)
    fig_dir = _write_figures(out, figures)
    atomic_write(out / "report.md", md)
    atomic_write(out / "index.html", page)
    paths = {"html": out / "index.html", "markdown": out / "report.md", "figures": fig_dir}
    paths.update({f"figure:{f.name}": fig_dir / f"{f.name}.png" for f in figures})
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m pipeline.report RUN_DIR [OUT_DIR]``: build the report, print its paths."""
    args = sys.argv[1:] if argv is None else argv
    if not 1 <= len(args) <= 2:
        print("usage: python -m pipeline.report RUN_DIR [OUT_DIR]", file=sys.stderr)
        return 2
    try:
        paths = build_report(*args)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(paths["html"])
    print(paths["markdown"])
    return 0
