"""HTML and Markdown report of a run directory ``data/<name>/``.

:func:`build_report` reads the run's ``manifest.json`` and ``results.parquet/`` and writes

* ``index.html``: self-contained (figures embedded as base64 PNG, inline CSS, no scripts,
  no external resources), opens from the file system;
* ``report.md``: the same content in Markdown, figures as PNG files in ``figures/``.

The report is built once as a list of :class:`Section` objects (text, tables, figures, code
blocks; :mod:`.blocks`) and rendered twice (:mod:`.render`), so the two files cannot drift
apart.  Which sections a run gets follows from its stated kind (:data:`.build.KIND_SECTIONS`,
one module per section in :mod:`.sections`); sections without data are omitted.  Every output
is written under a hidden temporary name and renamed into place: a failure leaves the previous
report (or none) intact.

Per-case profiles (the article's figures, convergence traces) are recomputed with
:func:`pipeline.run.cases.case_profiles`; the recordings are not read.  Figures (:mod:`.plots`) use
matplotlib's Agg canvas directly (headless, no global backend change) and the colours of
:mod:`pipeline.baselines.registry`, the same as in the Rerun recordings.

Command line: ``python -m pipeline.report data/<name> [OUT_DIR]`` (default ``data/<name>/report``).
"""

from ..errors import ReportError
from .blocks import Code, Figure, Heading, Section, Table, Text, fmt
from .build import build_report, build_sections
from .render import markdown_table, render_html, render_markdown
from .run import Run, load_run

__all__ = ["ReportError", "build_report", "build_sections", "load_run", "render_html",
           "render_markdown", "markdown_table", "fmt", "Run", "Section", "Text", "Table", "Figure",
           "Code", "Heading"]
