"""HTML and Markdown report of a run directory ``data/<name>/``.

:func:`build_report` reads the run's ``manifest.json`` and ``results.parquet/`` and writes

* ``index.html``: self-contained (figures embedded as base64 PNG, inline CSS, no scripts,
  no external resources), opens from the file system;
* ``report.md``: the same content in Markdown, figures as PNG files in ``figures/``.

The report is built once as a list of :class:`Section` objects (text, tables, figures, code
blocks) and rendered twice, so the two files cannot drift apart.  Sections that do not apply
to a run are omitted.  Every output is written under a temporary name starting with ``.`` and
renamed into place: a failure leaves the previous report (or none) intact.

Per-case profiles (the article's figures, convergence traces) are recomputed with
:func:`pipeline.cases.case_profiles`; the recordings are not read.  Figures use matplotlib's Agg
canvas directly (headless, no global backend change) and one color per method, the colors of
the Rerun recordings.

Command line: ``python -m pipeline.report data/<name> [OUT_DIR]`` (default ``data/<name>/report``).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import re
import shlex
import shutil
import sys
import tomllib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .errors import ReportError

__all__ = ["ReportError", "build_report", "build_sections", "load_run", "render_html",
           "render_markdown", "markdown_table", "fmt", "Run", "Section", "Text", "Table", "Figure",
           "Code", "Heading"]

SHARDS = "results.parquet"
MANIFEST = "manifest.json"
RECORDINGS = "recordings"
OK_STATUS = ("exact", "converged")
INPUTS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")
#: Columns :func:`pipeline.cases.case_profiles` needs.
PROFILE_INPUTS = ("case_id", "label", *INPUTS, "method", "tol", "max_iter", "s_v0", "samples",
                  "v_max", "a_max", "j_max")
#: Baselines with a profile, in legend order (``optimal_path`` has a duration only).
PROFILE_BASELINES = ("williams", "toppra_path", "toppra_waypoints", "ruckig")
RATIO_BASELINES = ("toppra_path", "optimal_path", "toppra_waypoints", "ruckig")
METHOD_ORDER = ("homotopy", "williams", "toppra_path", "toppra_waypoints", "ruckig", "optimal_path")
METHOD_NAMES = {
    "homotopy": "IOSTV-HF (homotopy)",
    "williams": "Williams 6th-order polynomial",
    "toppra_path": "TOPP-RA, same path",
    "toppra_waypoints": "TOPP-RA, through the waypoints",
    "ruckig": "Ruckig, jerk-limited",
    "optimal_path": "exact time-optimal on the path",
}
_DEFAULT_COLORS = {
    "homotopy": (31, 119, 180), "williams": (255, 127, 14), "toppra_path": (44, 160, 44),
    "toppra_waypoints": (214, 39, 40), "ruckig": (148, 103, 189),
}
DERIVATIVES = (("position", "deg"), ("velocity", "deg/s"), ("acceleration", "deg/s²"),
               ("jerk", "deg/s³"))
#: TOPP-RA on the path and through the waypoints often coincide: one is dashed.
LINESTYLES = {"toppra_waypoints": (0, (5, 2))}
#: Methods whose sampled jerk is smooth; the jerk axis is scaled to them (TOPP-RA's is spiky).
SMOOTH_JERK = ("homotopy", "williams", "ruckig")
CONTINUITY_COLORS = {"C2": "#1a9850", "C1": "#91cf60", "C0": "#fee08b", "-": "#bdbdbd"}
MAX_FAILURE_ROWS = 200
MAX_TRACES = 12
TOP = 10
DPI = 110
STYLE = {
    "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
    "xtick.labelsize": 10, "ytick.labelsize": 10, "axes.grid": True, "grid.alpha": 0.3,
    "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI,
    "savefig.dpi": DPI,
}



# ---------------------------------------------------------------------------------------------
# Section model: built once, rendered to HTML and to Markdown


@dataclass
class Text:
    """A paragraph; inline ```code``` and ``**bold**`` are rendered in both formats."""

    text: str


@dataclass
class Heading:
    """A sub-heading inside a section."""

    text: str


@dataclass
class Code:
    """A block of commands or preformatted text."""

    text: str


@dataclass
class Table:
    """A table of already formatted string cells.

    Attributes
    ----------
    frame : pandas.DataFrame
        Columns are the header; every cell a string.
    caption : str
    row_classes : list of str, optional
        A CSS class per row (HTML only, e.g. ``"ok"``/``"bad"``).
    """

    frame: pd.DataFrame
    caption: str = ""
    row_classes: list[str] | None = None


@dataclass
class Figure:
    """A PNG figure: embedded in HTML, a file ``figures/<name>.png`` next to the Markdown."""

    name: str
    png: bytes
    caption: str
    alt: str = ""


@dataclass
class Section:
    """A top-level section: a title, an anchor and blocks."""

    title: str
    anchor: str
    blocks: list = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# Loading a run


@dataclass
class Run:
    """A loaded run directory.

    Attributes
    ----------
    path : Path
    name : str
        The study name (manifest), else the directory name.
    manifest : dict
    df : pandas.DataFrame
        The results table in case order.
    study : pipeline.study.Study or None
        Re-parsed from the manifest's study text (None when that fails).
    recordings : list of Path
    """

    path: Path
    name: str
    manifest: dict
    df: pd.DataFrame
    study: object | None
    recordings: list

    @property
    def baselines(self) -> list[str]:
        """Baselines that have columns in the results, in :data:`METHOD_ORDER`."""
        return [b for b in METHOD_ORDER[1:] if f"{b}_status" in self.df.columns]


def _run_hint(path: Path, manifest: dict | None) -> str:
    name = (manifest or {}).get("study") or path.name
    study_file = (manifest or {}).get("study_file") or f"studies/{name}.toml"
    return f"run `python -m pipeline run {study_file}` first"


def load_run(run_dir) -> Run:
    """Read a run directory.

    Raises
    ------
    ReportError
        One line naming the path and what is missing or unreadable.
    """
    path = Path(run_dir)
    if not path.is_dir():
        raise ReportError(f"{path}: no such run directory ({_run_hint(path, None)})")
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise ReportError(f"{path}: no {MANIFEST} ({_run_hint(path, None)})")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ReportError(f"{manifest_path}: unreadable: {_one_line(err)}") from None
    if not isinstance(manifest, dict):
        raise ReportError(f"{manifest_path}: not a JSON object")
    shards = path / SHARDS
    if not shards.is_dir() or not any(shards.glob("*.parquet")):
        raise ReportError(f"{path}: no {SHARDS} ({_run_hint(path, manifest)})")
    try:
        df = pd.read_parquet(shards).reset_index(drop=True)
    except Exception as err:  # pyarrow raises many types for a damaged shard
        raise ReportError(f"{shards}: unreadable: {_one_line(err)}") from None
    missing = [c for c in ("case_id", "status", *INPUTS) if c not in df.columns]
    if missing:
        raise ReportError(f"{shards}: not a results table (no column {', '.join(missing)})")
    if "label" not in df.columns:
        df["label"] = ""
    df["label"] = df["label"].fillna("").astype(str)
    return Run(path=path, name=str(manifest.get("study") or path.name), manifest=manifest,
               df=df, study=_parse_study(manifest),
               recordings=sorted((path / RECORDINGS).glob("*.rrd")))


def _parse_study(manifest: dict):
    from .study import parse_study

    text = manifest.get("study_text")
    if not text:
        return None
    try:
        return parse_study(tomllib.loads(text), manifest.get("study_file") or "study.toml",
                           text=text)
    except Exception:  # an old or edited study format: the report goes on without axes
        return None


def _one_line(err: BaseException) -> str:
    return (f"{type(err).__name__}: {err}".splitlines() or [type(err).__name__])[0]


# ---------------------------------------------------------------------------------------------
# Formatting


def fmt(x, digits: int = 4) -> str:
    """A table cell: ``digits`` significant digits, integers as such, NaN as an en dash,
    magnitudes below 1e-9 as "≈0"."""
    if x is None:
        return "–"
    if isinstance(x, bool | np.bool_):
        return str(bool(x))
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        x = float(x)
        if math.isnan(x):
            return "–"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        if x == int(x) and abs(x) < 1e7:
            return str(int(x))
        if abs(x) < 1e-9:  # rounding noise of a zero (an overshoot of 3e-14 deg)
            return "≈0"
        return f"{x:.{digits}g}"
    return str(x)


def _cells(df: pd.DataFrame, digits: int = 4) -> pd.DataFrame:
    """Every cell of ``df`` formatted with :func:`fmt`."""
    out = df.copy().astype(object)
    for c in out.columns:
        out[c] = [fmt(v, digits) for v in df[c].tolist()]
    return out


def _rgb(method: str) -> tuple[float, float, float]:
    colors = _method_colors()
    c = colors.get(method, (140, 86, 75))  # brown for optimal_path and unknown methods
    return tuple(v / 255.0 for v in c)


def _method_colors() -> dict:
    try:
        from .recording import METHOD_COLORS
    except Exception:  # rerun-sdk missing: the same colors, from here
        return dict(_DEFAULT_COLORS)
    return {**_DEFAULT_COLORS, **METHOD_COLORS}


def _png(fig: MplFigure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    return buf.getvalue()


def _fig_num(label: str) -> int | None:
    m = re.fullmatch(r"fig(\d+)", label.strip().lower())
    return int(m.group(1)) if m else None


def _varying_inputs(df: pd.DataFrame) -> list[str]:
    cols = [c for c in (*INPUTS, "method") if c in df.columns]
    return [c for c in cols if df[c].astype(str).nunique() > 1]


def _case_columns(df: pd.DataFrame) -> list[str]:
    """``case_id``, ``label`` when used, and the inputs that vary across the run."""
    cols = ["case_id"]
    if df["label"].ne("").any():
        cols.append("label")
    return cols + _varying_inputs(df)


# ---------------------------------------------------------------------------------------------
# 1. Overview


def _overview(run: Run) -> Section:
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
        ("run directory", str(run.path)),
    ]
    blocks: list = []
    if m.get("description"):
        blocks.append(Text(str(m["description"])))
    blocks.append(Text(f"Generated {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')} from "
                       f"`{run.path}`."))
    status = m.get("status")
    if status and status != "complete":
        blocks.append(Text(f"**Warning: the run is {status}**: "
                           f"{len(df)} of {m.get('n_cases', '?')} cases have results."))
    blocks.append(Table(pd.DataFrame(prov, columns=["provenance", "value"]), "Provenance"))
    counts = df["status"].value_counts()
    order = [s for s in ("exact", "converged", "diverged", "max-iter", "infeasible", "error",
                         "failed") if s in counts] + [s for s in counts.index if s not in
                                                      ("exact", "converged", "diverged",
                                                       "max-iter", "infeasible", "error",
                                                       "failed")]
    ct = pd.DataFrame({"status": order, "cases": [str(int(counts[s])) for s in order]})
    classes = ["ok" if s in OK_STATUS else "bad" for s in order]
    blocks.append(Table(ct, "Cases by status", classes))
    return Section("Overview", "overview", blocks)


# ---------------------------------------------------------------------------------------------
# 2. The article: reproduction table


def _is_paper(run: Run) -> bool:
    return run.manifest.get("study") == "paper" or run.df["label"].map(_fig_num).notna().any()


def _reproduction(run: Run) -> Section | None:
    if not _is_paper(run):
        return None
    from .paper import reproduction_table

    rt = reproduction_table()
    ok = rt["reproduced"].eq("reproduced")
    text = Text(f"Each claim of the article recomputed from the model "
                f"(`pipeline.paper.reproduction_table()`, `python -m pipeline paper`): "
                f"**{int(ok.sum())} of {len(rt)} reproduced** at the printed precision; "
                "the reason column says why the others are not.")
    table = Table(_cells(rt, 6), "Reproduction of the article's claims",
                  ["ok" if v else "bad" for v in ok])
    return Section("Reproduction of the article", "reproduction", [text, table])


# ---------------------------------------------------------------------------------------------
# 3. The article's figures, per case


def _figure_cases(df: pd.DataFrame) -> pd.DataFrame:
    """One row per article figure label: the closed-form case (else the first solved one)."""
    d = df[df["label"].map(_fig_num).notna()].copy()
    if d.empty:
        return d
    d["_fig"] = d["label"].map(_fig_num)
    d["_pref"] = np.where(d["method"].eq("closed-form"), 0,
                          np.where(d["status"].isin(OK_STATUS), 1, 2))
    d = d.sort_values(["_fig", "_pref"], kind="stable").drop_duplicates("label")
    return d.drop(columns=["_fig", "_pref"])


def _article_figures(run: Run) -> Section | None:
    if not _is_paper(run):
        return None
    cases = _figure_cases(run.df)
    cases = cases[cases["status"].isin(OK_STATUS)]
    if cases.empty:
        return None
    from .cases import case_profiles

    baselines = {b: True for b in PROFILE_BASELINES if b in run.baselines}
    _, recs = case_profiles(cases[list(PROFILE_INPUTS)], baselines)
    by_id = {r.case_id: r for r in recs}
    blocks: list = [Text(
        "One figure per article figure (closed-form solution), laid out like the article: "
        "position, velocity, acceleration and jerk against time. Each method is drawn on its "
        "own time axis, from 0 to its own duration (in the legend); the dashed line is t_v, "
        "the black dots the waypoints. The profiles are recomputed with the installed library; "
        "the tables are the run's results. t_s / T is the homotopy's duration over the "
        "method's (above 1: the time-optimal baselines are faster under the homotopy's own "
        "peak |v| and |a|). " + RATIO_CAVEAT)]
    for row in cases.itertuples(index=False):
        rec = by_id.get(row.case_id)
        if rec is None:
            continue
        r = row._asdict()
        title = _figure_title(r)
        blocks.append(Heading(f"Figure {_fig_num(r['label'])} ({r['label']})"))
        notes = _baseline_notes(r, run.baselines, rec.profiles)
        fig = _profiles_figure(title, rec.profiles, r, notes)
        caption = f"{title}. Case `{r['case_id']}`."
        if notes:
            caption += " Not drawn: " + "; ".join(notes) + "."
        newer = [b for b in run.baselines if b in rec.profiles and r.get(f"{b}_status") != "ok"]
        if newer:
            caption += (" Drawn although the run recorded a failure (the installed library "
                        f"solves it now): {', '.join(newer)}; its table row is the run's.")
        blocks.append(Figure(f"{r['label']}-profiles", _png(fig), caption,
                             f"profiles of {r['label']}"))
        blocks.append(Table(_summary_table(r, run.baselines),
                            f"{r['label']}: homotopy against the baselines"))
    return Section("The article's figures", "figures", blocks)


def _figure_title(r: dict) -> str:
    via = r["via"]
    if np.isfinite(via):
        path = (f"q0 {fmt(r['q0'])}° → θv {fmt(via)}° at t_v {fmt(r['t_v'])} s → "
                f"S_f {fmt(r['final'])}° at t_s {fmt(r['t_s'])} s")
        shape = f"n {fmt(r['n'], 6)}, a {fmt(r['a'], 6)}, n_v {fmt(r['n_v'], 6)}, a_v {fmt(r['a_v'], 6)}"
    else:
        path = f"q0 {fmt(r['q0'])}° → S_f {fmt(r['final'])}° at t_s {fmt(r['t_s'])} s"
        shape = f"n {fmt(r['n'], 6)}, a {fmt(r['a'], 6)}"
    return f"{r['label']}: {path}; {shape}"


def _baseline_notes(r: dict, baselines: list[str], profiles: dict) -> list[str]:
    """Why a requested baseline has no curve (its recomputed or stored status)."""
    notes = []
    for b in baselines:
        if b in PROFILE_BASELINES and b not in profiles:
            status = str(r.get(f"{b}_status") or "no profile")
            notes.append(f"{b} ({_short(status, 70)})")
    return notes


def _short(s: str, n: int) -> str:
    s = " ".join(str(s).split())
    return s if len(s) <= n else s[: n - 1] + "…"


def _profiles_figure(title: str, profiles: dict, r: dict, notes: list[str]) -> MplFigure:
    """Four stacked panels (position, velocity, acceleration, jerk) of every method."""
    fig = MplFigure(figsize=(9.0, 10.5), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    handles = []
    jerk_scale = 0.0
    methods = [m for m in METHOD_ORDER if m in profiles]
    for method in methods:
        t, Y = profiles[method]
        lw = 2.4 if method == "homotopy" else 1.6
        ls = LINESTYLES.get(method, "-")
        for k, ax in enumerate(axs):
            ax.plot(t, Y[k], color=_rgb(method), lw=lw, ls=ls,
                    zorder=3 if method == "homotopy" else 2)
        if method in SMOOTH_JERK:
            jerk_scale = max(jerk_scale, float(np.nanmax(np.abs(Y[3]))))
        handles.append(Line2D([], [], color=_rgb(method), lw=lw, ls=ls,
                              label=f"{METHOD_NAMES.get(method, method)}: {t[-1]:.3f} s"))
    _clip_jerk(axs[3], profiles, jerk_scale)
    t_v, via = r["t_v"], r["via"]
    wp_t = [0.0, r["t_s"]] if not np.isfinite(via) else [0.0, t_v, r["t_s"]]
    wp_q = [r["q0"], r["final"]] if not np.isfinite(via) else [r["q0"], via, r["final"]]
    axs[0].plot(wp_t, wp_q, "o", color="black", ms=6, zorder=5)
    handles.append(Line2D([], [], marker="o", ls="", color="black", label="waypoints"))
    if np.isfinite(t_v):
        for ax in axs:
            ax.axvline(t_v, color="0.35", ls="--", lw=1.0, zorder=1)
        handles.append(Line2D([], [], color="0.35", ls="--", lw=1.0, label=f"t_v = {fmt(t_v)} s"))
    for k, (ax, (name, unit)) in enumerate(zip(axs, DERIVATIVES, strict=True)):
        ax.set_ylabel(f"{name} ({unit})")
        if k:  # not on the position panel: it would stretch its range to 0
            ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    axs[-1].set_xlabel("time (s)")
    axs[-1].set_xlim(left=0.0)
    for note in notes:
        handles.append(Line2D([], [], ls="", label=f"not drawn: {_short(note, 60)}"))
    fig.suptitle(_short(title, 110), fontsize=12)
    fig.legend(handles=handles, loc="outside lower center", ncol=2, frameon=False)
    return fig


def _clip_jerk(ax, profiles: dict, scale: float) -> None:
    """Scale the jerk axis to the smooth methods; say by how much TOPP-RA's exceeds it."""
    if not (scale > 0 and np.isfinite(scale)):
        return
    over = []
    for m, (_, Y) in profiles.items():
        peak = float(np.nanmax(np.abs(Y[3])))
        if m not in SMOOTH_JERK and peak > 1.15 * scale:
            over.append(f"{METHOD_NAMES.get(m, m)}: peak {peak:.3g}")
    ax.set_ylim(-1.15 * scale, 1.15 * scale)
    if over:
        ax.text(0.01, 0.97, "clipped: " + "; ".join(over) + " deg/s³", transform=ax.transAxes,
                va="top", ha="left", fontsize=8.5, color="0.25",
                bbox=dict(boxstyle="round", fc="white", ec="0.8", alpha=0.85))


def _summary_table(r: dict, baselines: list[str]) -> pd.DataFrame:
    """Rows: methods; columns: status, duration, t_s / T, overshoot, peaks, continuity."""
    head = ["method", "status", "duration (s)", "t_s / T", "overshoot (deg)", "peak |v| (deg/s)",
            "peak |a| (deg/s²)", "peak |j| (deg/s³)", "continuity at t_v"]
    rows = [["homotopy", r["status"], r["t_s"], 1.0, r.get("overshoot"), r.get("v_peak"),
             r.get("a_peak"), r.get("j_peak"), r.get("continuity")]]
    for b in baselines:
        status = str(r.get(f"{b}_status") or "")
        rows.append([b, _short(status, 60), r.get(f"{b}_duration"), r.get(f"{b}_ratio"),
                     *(r.get(f"{b}_{k}") for k in ("overshoot", "v_peak", "a_peak", "j_peak",
                                                   "continuity"))])
    return _cells(pd.DataFrame(rows, columns=head))


# ---------------------------------------------------------------------------------------------
# 4. Convergence of the fixed-point iteration


def _convergence(run: Run) -> Section | None:
    df = run.df
    fp = df[df.get("method", pd.Series("", index=df.index)).eq("fixed-point")]
    if fp.empty or "iterations" not in fp:
        return None
    blocks: list = [Text(
        "The article's feedback iteration (9) is the affine map S_v ← θv − r (S_f − S_v): it "
        "converges iff r < 1, linearly with rate r, to the closed form S_v* = (θv − r S_f) / "
        "(1 − r). The predicted count is the number of steps r^k |S_v0 − S_v*| takes to reach "
        "the tolerance.")]
    sample = _trace_sample(fp)
    if not sample.empty:
        from .cases import case_profiles

        _, recs = case_profiles(sample[list(PROFILE_INPUTS)], {})
        traces = {r.case_id: r.trace for r in recs if r.trace is not None and len(r.trace)}
        if traces:
            n_all = len(_iterating(fp))
            what = (f"all {n_all} fixed-point cases that iterate" if len(traces) == n_all
                    else f"{len(traces)} of {n_all} fixed-point cases that iterate, evenly spread "
                    "over the range of r")
            blocks.append(Figure("convergence-traces", _png(_traces_figure(sample, traces)),
                                 f"S_v,i and |residual| against the iteration, {what}; color: r."))
    valid = fp[np.isfinite(fp["r"].to_numpy(float)) & (fp["iterations"].to_numpy(float) > 0)]
    if not valid.empty:
        blocks.append(Figure("iterations-vs-r", _png(_iterations_figure(valid)),
                             "Observed and predicted iteration counts against r; cases that did "
                             "not converge are marked at the iteration where they stopped. The "
                             "article's counts (where printed) used an unstated stopping rule."))
    counts = fp["status"].value_counts()
    blocks.append(Text("Fixed-point cases: " + ", ".join(f"{int(v)} {k}" for k, v in
                                                         counts.items()) + "."))
    return Section("Convergence of the fixed-point iteration", "convergence", blocks)


def _iterating(fp: pd.DataFrame) -> pd.DataFrame:
    """Fixed-point cases with a via point that ran the iteration (converged or not)."""
    return fp[fp["status"].isin(("converged", "diverged", "max-iter"))
              & np.isfinite(fp["r"].to_numpy(float))]


def _trace_sample(fp: pd.DataFrame) -> pd.DataFrame:
    """Up to :data:`MAX_TRACES` fixed-point cases, evenly spread over the sorted r."""
    d = _iterating(fp).sort_values("r", kind="stable")
    if len(d) <= MAX_TRACES:
        return d
    conv = d[d["status"].eq("converged")]
    other = d[~d["status"].eq("converged")]
    n_other = min(len(other), MAX_TRACES // 3 if len(conv) else MAX_TRACES)
    parts = [_spread(conv, MAX_TRACES - n_other), _spread(other, n_other)]
    return pd.concat(parts).sort_values("r", kind="stable")


def _spread(d: pd.DataFrame, k: int) -> pd.DataFrame:
    """``k`` rows evenly spread over ``d`` (sorted), first and last included."""
    if k <= 0 or d.empty:
        return d.iloc[:0]
    return d.iloc[np.unique(np.round(np.linspace(0, len(d) - 1, min(k, len(d)))).astype(int))]


def _norm(values: np.ndarray):
    v = values[np.isfinite(values)]
    if v.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(v.min()), float(v.max())
    if lo > 0 and hi / lo > 20:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def _traces_figure(sample: pd.DataFrame, traces: dict) -> MplFigure:
    fig = MplFigure(figsize=(11.0, 4.6), layout="constrained")
    ax_s, ax_r = fig.subplots(1, 2)
    r_all = sample["r"].to_numpy(float)
    norm = _norm(r_all)
    cmap = matplotlib.colormaps["viridis"]
    longest = 1
    drawn = []
    for row in sample.itertuples(index=False):
        tr = traces.get(row.case_id)
        if tr is None:
            continue
        i = tr["i"].to_numpy(float)
        s = tr["S_v"].to_numpy(float)
        res = np.abs(tr["residual"].to_numpy(float))
        longest = max(longest, int(i.max()) if i.size else 1)
        color = cmap(norm(row.r))
        name = f"{row.label} " if row.label else ""
        label = f"{name}r = {row.r:.4g} ({row.status})"
        ok = np.isfinite(s)
        ls = "-" if row.status == "converged" else "--"
        ax_s.plot(i[ok], s[ok], color=color, lw=1.6, ls=ls, label=label)
        drawn.append(row.case_id)
        good = np.isfinite(res) & (res > 0)
        ax_r.plot(i[good], res[good], color=color, lw=1.6, ls=ls)
    for ax in (ax_s, ax_r):
        ax.set_xlabel("iteration i")
        if longest > 200:
            ax.set_xscale("symlog", linthresh=10)
    _clip_diverged(ax_s, sample, traces, "S_v")
    _clip_diverged(ax_r, sample, traces, "residual")
    ax_s.set_ylabel("S_v,i (deg)")
    ax_s.set_title("feedback value S_v,i")
    ax_r.set_yscale("log")
    ax_r.set_ylabel("|residual| (deg)")
    ax_r.set_title("|residual| (log scale)")
    fig.legend(*ax_s.get_legend_handles_labels(), loc="outside lower center", fontsize=9,
               ncol=min(4, max(1, len(drawn))), frameon=False)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax_r, label="r = P(t_v; t_s, n, a)")
    return fig


def _clip_diverged(ax, sample: pd.DataFrame, traces: dict, column: str) -> None:
    """Scale an axis to the cases that did not diverge; the diverged ones leave it."""
    div = sample["status"].eq("diverged").to_numpy()
    keep = [traces[c][column].to_numpy(float) for c in sample["case_id"][~div] if c in traces]
    keep = [v[np.isfinite(v) & ((v > 0) if column == "residual" else True)] for v in keep]
    keep = [np.abs(v) if column == "residual" else v for v in keep if v.size]
    if not div.any() or not keep:
        return
    lo, hi = min(float(v.min()) for v in keep), max(float(v.max()) for v in keep)
    if column == "residual":
        ax.set_ylim(lo / 10.0, hi * 1e3)
    else:
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.98, 0.02 if column != "residual" else 0.96,
            f"{int(div.sum())} diverged case(s) leave the axis", ha="right",
            va="bottom" if column != "residual" else "top", transform=ax.transAxes, fontsize=9,
            color="0.25")


def _iterations_figure(fp: pd.DataFrame) -> MplFigure:
    fig = MplFigure(figsize=(8.5, 5.0), layout="constrained")
    ax = fig.subplots()
    r = fp["r"].to_numpy(float)
    it = fp["iterations"].to_numpy(float)
    pred = fp["predicted_iterations"].to_numpy(float) if "predicted_iterations" in fp else \
        np.full(len(fp), np.nan)
    conv = fp["status"].eq("converged").to_numpy()
    blue = _rgb("homotopy")
    ax.scatter(r[conv], it[conv], s=36, color=blue, alpha=0.75, label="observed (converged)",
               zorder=3)
    okp = np.isfinite(pred) & (pred > 0)
    ax.scatter(r[okp], pred[okp], s=70, facecolors="none", edgecolors="black", lw=1.0,
               label="predicted", zorder=4)
    markers = {"diverged": ("X", "#d62728"), "max-iter": ("s", "#ff7f0e")}
    for status, (mk, color) in markers.items():
        sel = fp["status"].eq(status).to_numpy()
        if sel.any():
            ax.scatter(r[sel], it[sel], s=60, marker=mk, color=color, zorder=5,
                       label=f"{status} ({int(sel.sum())})")
    _article_iterations(ax, fp)
    if len(fp) <= MAX_TRACES and fp["label"].ne("").any():
        points: dict = {}
        for x, y, lab in zip(r, it, fp["label"], strict=True):
            points.setdefault((round(x, 6), y), []).append(lab)
        for (x, y), labs in points.items():
            ax.annotate(", ".join(labs), (x, y), xytext=(6, -12), textcoords="offset points",
                        fontsize=9)
    if np.nanmax(r) > 1.0:
        ax.axvline(1.0, color="0.3", ls="--", lw=1.0)
        ax.text(1.0, 0.02, " r = 1", transform=ax.get_xaxis_transform(), va="bottom", fontsize=9)
    ax.set_yscale("log")
    if np.nanmin(r) > 0 and np.nanmax(r) / np.nanmin(r) > 50:
        ax.set_xscale("log")
    ax.set_xlabel("r = P(t_v; t_s, n, a)")
    ax.set_ylabel("iterations")
    ax.set_title("iterations of the fixed-point method against r")
    ax.legend(loc="upper left")
    return fig


def _article_iterations(ax, fp: pd.DataFrame) -> None:
    """The article's printed iteration counts, for the cases labelled with its figures."""
    from .paper import ARTICLE_ITERATIONS

    sel = fp[fp["label"].isin(list(ARTICLE_ITERATIONS))]
    sel = sel.drop_duplicates("label")
    if sel.empty:
        return
    ax.scatter(sel["r"].to_numpy(float), [ARTICLE_ITERATIONS[k] for k in sel["label"]], s=70,
               marker="D", color=_rgb("williams"), edgecolors="black", lw=0.6, zorder=6,
               label="the article's printed count")


# ---------------------------------------------------------------------------------------------
# 5. Sweeps


@dataclass
class _Grid:
    """Cases of a study indexed by their position along each axis."""

    axes: list  # [(axis name, column or None, length)]
    index: pd.DataFrame  # one column per axis (positions), aligned with the results


def _axis_column(name: str) -> str | None:
    section, _, key = name.partition(".")
    return key if section in ("inputs", "limits", "solver") else None


def _grid(run: Run) -> _Grid | None:
    """Axis positions of every case, from the study's expansion order (first slowest)."""
    study = run.study
    if study is None or not study.axes:
        return None
    axes = [(n, _axis_column(n), int(k)) for n, k in study.axes]
    order = study.cases()["case_id"]
    pos = pd.Series(np.arange(len(order)), index=order.to_numpy())
    k = run.df["case_id"].map(pos)
    if k.isna().any():
        return None
    idx = np.unravel_index(k.to_numpy(np.int64), [n for _, _, n in axes])
    return _Grid(axes, pd.DataFrame({n: i for (n, _, _), i in zip(axes, idx, strict=True)},
                                    index=run.df.index))


def _sweep_axes(run: Run, grid: _Grid) -> list:
    df = run.df
    out = []
    for name, col, n in grid.axes:
        if col and n > 1 and col in df and pd.api.types.is_numeric_dtype(df[col]):
            out.append((name, col, n))
    return out


def _sweeps(run: Run) -> Section | None:
    grid = _grid(run)
    if grid is None:
        return None
    axes = _sweep_axes(run, grid)
    if len(axes) < 2:
        return None
    (xa, xc, _), (ya, yc, _) = axes[:2]
    mask, fixed = _fix_other_axes(run, grid, {xa, ya})
    blocks: list = [Text(
        f"Grid axes: {' × '.join(f'`{n}` ({k})' for n, _, k in grid.axes)}. Heat maps over "
        f"`{xc}` × `{yc}`" + (f", the other axes fixed at {', '.join(fixed)}" if fixed else "")
        + "." + (" Gray cells: no value (the case failed)." if not run.df.loc[mask, "status"]
                 .isin(OK_STATUS).all() else ""))]
    maps = _heat_metrics(run.df)
    marks = _article_points(run.df[mask], xc, yc)
    fig = _heatmaps_figure(run.df[mask], grid.index[mask], (xa, xc), (ya, yc), maps, marks)
    caption = f"{', '.join(lbl for _, lbl, _ in maps)} over {xc} × {yc}."
    if marks:
        caption += " Stars: the article's " + ", ".join(m[0] for m in marks) + " (same other inputs)."
    blocks.append(Figure("sweep-heatmaps", _png(fig), caption))
    ratios = [b for b in ("toppra_path", "optimal_path", "toppra_waypoints", "ruckig")
              if f"{b}_ratio" in run.df and np.isfinite(run.df[f"{b}_ratio"].to_numpy(float)).any()]
    if ratios:
        blocks.append(Figure("ratio-histogram", _png(_ratio_histogram(run.df, ratios)),
                             "Distribution of t_s / T* over all cases: the homotopy's duration "
                             "over the time-optimal duration under the same peak |v|, |a|. "
                             + RATIO_CAVEAT))
    blocks += _best_tables(run)
    return Section("Sweeps", "sweeps", blocks)


#: Why t_s / T* can be below 1 (measured; see tests/test_timeoptimal.py).
RATIO_CAVEAT = ("The planners start and end at rest and keep the velocity continuous; a homotopy "
                "trajectory that jumps in velocity at t_v (C0) or ends moving (the article's "
                "sharp end) can therefore beat them (t_s / T* < 1). For C1 trajectories that end at "
                "rest, t_s / T* >= 1 holds (exactly for optimal_path, within toppra's error).")


def _fix_other_axes(run: Run, grid: _Grid, keep: set) -> tuple[np.ndarray, list[str]]:
    """Rows with every other axis at its first position (the method axis: closed form)."""
    df = run.df
    mask = np.ones(len(df), bool)
    fixed = []
    for name, col, n in grid.axes:
        if name in keep or n <= 1:
            continue
        pos = grid.index[name].to_numpy()
        want = 0
        if col == "method" and df["method"].eq("closed-form").any():
            want = int(pos[df["method"].eq("closed-form").to_numpy()][0])
        sel = pos == want
        mask &= sel
        if col and col in df:
            fixed.append(f"`{col}` = {fmt(df.loc[sel, col].iloc[0], 6)}")
        else:
            first = df.loc[sel].iloc[0]
            cols = [c for c in ("label", *INPUTS) if c in df and df[c].astype(str).nunique() > 1]
            fixed.append(f"`{name}` at its first value ("
                         + ", ".join(f"{c} = {fmt(first[c], 6)}" for c in cols[:4]) + ")")
    return mask, fixed


def _article_points(df: pd.DataFrame, xc: str, yc: str) -> list:
    """The article's figures whose other inputs equal the map's: (label, x, y) inside it."""
    if df.empty or xc not in INPUTS or yc not in INPUTS:
        return []
    from .paper import FIGURES

    first = df.iloc[0]
    out = []
    for label, p in FIGURES.items():
        same = all(np.isclose(p[k], float(first[k]), rtol=1e-3, atol=1e-9)
                   for k in INPUTS if k not in (xc, yc))
        x, y = p[xc], p[yc]
        inside = (df[xc].min() <= x <= df[xc].max()) and (df[yc].min() <= y <= df[yc].max())
        if same and inside:
            out.append((label, x, y))
    return out


def _heat_metrics(df: pd.DataFrame) -> list:
    """(column, label with unit, kind) of the heat maps present in the results."""
    out = [("overshoot", "overshoot (deg)", "num"), ("j_peak", "peak |jerk| (deg/s³)", "num")]
    if "toppra_path_ratio" in df:
        out.append(("toppra_path_ratio", "t_s / T* (toppra_path)", "num"))
    elif "optimal_path_ratio" in df:
        out.append(("optimal_path_ratio", "t_s / T* (optimal_path)", "num"))
    out.append(("continuity", "continuity class at t_v", "cat"))
    return [m for m in out if m[0] in df]


def _axis_values(df: pd.DataFrame, pos: np.ndarray, col: str, n: int) -> np.ndarray:
    vals = np.full(n, np.nan)
    s = pd.Series(df[col].to_numpy(float)).groupby(pos).first()
    vals[s.index.to_numpy(int)] = s.to_numpy()
    return vals


def _edges(v: np.ndarray) -> tuple[np.ndarray, bool]:
    """Cell edges around sorted values; geometric spacing gives log edges (and a log axis)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]), False
    log = bool(np.all(v > 0))
    if log:
        d = np.diff(np.log(v))
        log = bool(np.all(d > 0) and np.allclose(d, d[0], rtol=1e-3))
    w = np.log(v) if log else v
    mid = (w[1:] + w[:-1]) / 2
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return (np.exp(e) if log else e), log


def _heatmaps_figure(df, index, x, y, maps, marks=()) -> MplFigure:
    (xa, xc), (ya, yc) = x, y
    px, py = index[xa].to_numpy(), index[ya].to_numpy()
    nx, ny = int(px.max()) + 1, int(py.max()) + 1
    xv, yv = _axis_values(df, px, xc, nx), _axis_values(df, py, yc, ny)
    ox, oy = np.argsort(xv), np.argsort(yv)
    (ex, logx), (ey, logy) = _edges(xv[ox]), _edges(yv[oy])
    ncols = 2 if len(maps) > 1 else 1
    nrows = math.ceil(len(maps) / ncols)
    fig = MplFigure(figsize=(6.2 * ncols, 4.8 * nrows), layout="constrained")
    axs = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    for ax, (col, label, kind) in zip(axs, maps, strict=False):
        Z = np.full((ny, nx), np.nan) if kind == "num" else np.full((ny, nx), None, object)
        Z[py, px] = df[col].to_numpy(float if kind == "num" else object)
        Z = Z[np.ix_(oy, ox)]
        ax.set_facecolor("#d9d9d9")
        if kind == "num":
            _numeric_map(fig, ax, ex, ey, Z.astype(float), label)
        else:
            _category_map(ax, ex, ey, Z)
        for name, mx, my in marks:
            ax.plot(mx, my, marker="*", ms=15, color="white", mec="black", mew=1.0, zorder=5)
            ax.annotate(name, (mx, my), xytext=(-9, -9), textcoords="offset points", fontsize=10,
                        ha="right", va="top",
                        color="black", bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.8))
        ax.set_title(label)
        ax.set_xlabel(xc + (" (log)" if logx else ""))
        ax.set_ylabel(yc + (" (log)" if logy else ""))
        ax.grid(False)
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
    for ax in axs[len(maps):]:
        ax.set_visible(False)
    return fig


def _numeric_map(fig, ax, ex, ey, Z, label) -> None:
    v = Z[np.isfinite(Z)]
    norm, extend = None, "neither"
    if v.size and v.min() > 0 and v.max() / v.min() > 100:
        norm = LogNorm(float(v.min()), float(v.max()))
    elif v.size:
        lo, hi = np.percentile(v, [1.0, 99.0])
        clip = (hi - lo) < 0.6 * (v.max() - v.min())  # a few outliers would flatten the map
        lo, hi = (float(lo), float(hi)) if clip else (float(v.min()), float(v.max()))
        norm = Normalize(lo, hi if hi > lo else lo + 1e-12)
        extend = "both" if clip else "neither"
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), cmap="viridis", norm=norm,
                         shading="flat")
    if isinstance(norm, LogNorm):
        fig.colorbar(mesh, ax=ax, label=label + " (log color)")
    else:
        fig.colorbar(mesh, ax=ax, extend=extend,
                     label=label + (" (1st-99th percentile)" if extend != "neither" else ""))


def _category_map(ax, ex, ey, Z) -> None:
    cats = list(CONTINUITY_COLORS)
    code = np.full(Z.shape, np.nan)
    for k, c in enumerate(cats):
        code[Z == c] = k
    cmap = ListedColormap([CONTINUITY_COLORS[c] for c in cats])
    norm = BoundaryNorm(np.arange(len(cats) + 1) - 0.5, len(cats))
    ax.pcolormesh(ex, ey, np.ma.masked_invalid(code), cmap=cmap, norm=norm, shading="flat")
    present = [c for c in cats if (Z == c).any()]
    handles = [Patch(color=CONTINUITY_COLORS[c], label={"-": "point to point"}.get(c, c))
               for c in present]
    ax.legend(handles=handles, loc="lower left", framealpha=0.9, fontsize=9)


def _ratio_histogram(df: pd.DataFrame, names: list[str]) -> MplFigure:
    fig = MplFigure(figsize=(8.5, 4.6), layout="constrained")
    ax = fig.subplots()
    vals = {b: df[f"{b}_ratio"].to_numpy(float) for b in names}
    vals = {b: v[np.isfinite(v)] for b, v in vals.items()}
    allv = np.concatenate(list(vals.values()))
    bins = np.histogram_bin_edges(allv, bins=min(50, max(10, int(np.sqrt(allv.size)))))
    for b, v in vals.items():
        ax.hist(v, bins=bins, histtype="stepfilled", alpha=0.3, color=_rgb(b))
        ax.hist(v, bins=bins, histtype="step", lw=1.8, color=_rgb(b),
                label=f"{b} (median {np.median(v):.3f}, {v.size} cases)")
    ax.axvline(1.0, color="0.3", ls="--", lw=1.0)
    ax.set_xlabel("t_s / T*  (homotopy duration / time-optimal duration)")
    ax.set_ylabel("cases")
    ax.set_title("how far the homotopy is from time-optimal")
    ax.legend()
    return fig


def _best_specs(df: pd.DataFrame) -> list:
    """(column, ascending, title) of the best-case tables."""
    specs = [("overshoot", True, "least overshoot"), ("j_peak", True, "least peak |jerk|"),
             ("a_peak", True, "least peak |acceleration|")]
    ratio = next((f"{b}_ratio" for b in ("toppra_path", "optimal_path") if f"{b}_ratio" in df),
                 None)
    if ratio:
        specs.append((ratio, True, f"t_s / T* closest to 1 ({ratio[:-6]}: nearest time-optimal)"))
        specs.append((ratio, False, f"largest t_s / T* ({ratio[:-6]}: most slack)"))
    return [s for s in specs if s[0] in df]


def _best_tables(run: Run) -> list:
    df = run.df[run.df["status"].isin(OK_STATUS)]
    note, query = "solved cases only", 'status in ["exact", "converged"]'
    if df["method"].nunique() > 1 and df["method"].eq("closed-form").any():
        df = df[df["method"].eq("closed-form")]  # a converged iteration is the same trajectory
        note = "closed-form cases only: a converged iteration gives the same trajectory"
        query = 'method == "closed-form"'
    elif len(df) == len(run.df):
        query = ""
    if df.empty:
        return []
    base = _case_columns(run.df)
    metrics = [c for c in ("overshoot", "j_peak", "a_peak", "toppra_path_ratio",
                           "optimal_path_ratio", "continuity") if c in df]
    blocks: list = [Heading(f"Best cases (top {TOP}, {note})"),
                    Text("Columns are named as in `results.parquet` (and for `--best`). Units: "
                         "overshoot deg, a_peak deg/s², j_peak deg/s³; t_s / T* ratios have none.")]
    for col, asc, title in _best_specs(df):
        d = df[np.isfinite(df[col].to_numpy(float))]
        d = d.sort_values(col, ascending=asc, kind="stable").head(TOP)
        cols = base + [c for c in [col, *metrics] if c not in base]
        cols = list(dict.fromkeys(cols))
        best = f"--best {col}" + ("" if asc else ":max") + f" --limit {TOP}"
        if query:
            best = f"--query {shlex.quote(query)} {best}"
        blocks.append(Table(_cells(d[cols]), f"{title}; open them with `{_view_cmd(run, best)}`"))
    return blocks


# ---------------------------------------------------------------------------------------------
# 6. Failures


def _failures(run: Run) -> Section | None:
    df = run.df
    bad = df[~df["status"].isin(OK_STATUS)]
    blocks: list = []
    if not bad.empty:
        ids = ["case_id", "label"] if df["label"].ne("").any() else ["case_id"]
        cols = list(dict.fromkeys([*ids, "method", "status",
                                   *(c for c in ("r", "iterations") if c in df), "message",
                                   *_varying_inputs(df)]))
        cols = [c for c in cols if c in df]
        shown = bad.head(MAX_FAILURE_ROWS)
        blocks.append(Text(f"**{len(bad)} of {len(df)} cases** are neither exact nor converged."
                           + (f" The first {MAX_FAILURE_ROWS} are listed; {len(bad) - len(shown)} "
                              "more are in `results.parquet`." if len(bad) > len(shown) else "")))
        t = shown[cols].copy()
        if "message" in t:
            t["message"] = t["message"].fillna("").map(lambda s: _short(s, 160))
        blocks.append(Table(_cells(t), "Cases that did not solve"))
        if bad["status"].eq("diverged").any():
            blocks.append(Text("`diverged`: r > 1, the article's iteration (9) moves away from "
                               "S_v*; the closed form solves these inputs."))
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
        bad = ~(s.eq("ok") | s.eq("") | s.str.startswith("n/a"))
        for status, group in run.df[bad].groupby(s[bad], sort=True):
            ex = ", ".join(group["case_id"].head(3))
            rows.append([b, _short(status, 160), str(len(group)), ex])
    if not rows:
        return None
    return pd.DataFrame(rows, columns=["baseline", "status", "cases", "example case ids"])


# ---------------------------------------------------------------------------------------------
# 7. Recordings


def _default_dir(run: Run) -> bool:
    try:
        return run.path.resolve() == (Path.cwd() / "data" / run.name).resolve()
    except OSError:
        return False


def _view_cmd(run: Run, extra: str = "") -> str:
    out = "" if _default_dir(run) else f" --out {shlex.quote(str(run.path))}"
    return f"python -m pipeline view {shlex.quote(run.name)}{out}" + (f" {extra}" if extra else "")


def _recordings(run: Run) -> Section | None:
    if not run.recordings:
        return None
    df = run.df
    first = _figure_cases(df) if _is_paper(run) else df
    case = str((first if not first.empty else df)["case_id"].iloc[0])
    lines = [
        "# every case (all chunk files pool into one recording)",
        _view_cmd(run),
        "# one case",
        _view_cmd(run, f"--case {case}"),
        "# the 20 cases with the least overshoot (any results column; COLUMN:max for largest)",
        _view_cmd(run, "--best overshoot --limit 20"),
    ]
    if (~df["status"].isin(OK_STATUS)).any():
        lines += ["# the cases that did not solve",
                  _view_cmd(run, "--query " + shlex.quote('status not in ["exact", "converged"]'))]
    lines += [
        "# on a machine without a display: serve the web viewer",
        _view_cmd(run, "--web"),
        "# or the Rerun viewer directly",
        f"rerun {shlex.quote(str(run.path / RECORDINGS))}/*.rrd",
    ]
    text = Text(f"{len(run.recordings)} recording file(s) in `{run.path / RECORDINGS}`, one per "
                "chunk, with one recording id: the viewer shows them as one recording. "
                "`--case`, `--query` and `--best` write the chosen cases to a small file under "
                "`views/` first.")
    return Section("Opening the recordings", "recordings", [text, Code("\n".join(lines))])


# ---------------------------------------------------------------------------------------------
# Building and rendering


def _limits(run: Run) -> Section | None:
    """Limits-first studies: the shortest durations of every method under the same limits."""
    df = run.df
    if "limits_status" not in df:
        return None
    methods = [("homotopy (shortest t_s)", "t_s")] + [
        (name, f"{name}_duration") for name in ("williams", "toppra_path", "optimal_path",
                                                "toppra_waypoints", "ruckig")
        if f"{name}_duration" in df]
    limit_cols = [c for c in ("v_max", "a_max", "j_max") if c in df]
    cols = ["case_id", *[c for c in _varying_inputs(df) if c not in limit_cols], *limit_cols,
            "limits_status"]
    table = df[[c for c in dict.fromkeys(cols) if c in df]].copy()
    for label, col in methods:
        table[f"{label} (s)"] = df[col]
    blocks = [Text("Joint limits were given instead of a duration: the homotopy's t_s is the "
                   "shortest (t_v / t_s fixed, found on a grid of scales and refined by bisection) "
                   "that respects them; Williams' polynomial is stretched to its own shortest "
                   "feasible duration (closed form); toppra, the exact optimum and ruckig use the "
                   "same limits (ruckig: no jerk limit when j_max is absent)."),
              Table(_cells(table), "Shortest durations under the limits")]
    return Section("Limits-first durations", "limits", blocks)


# ---------------------------------------------------------------------------------------------
# Design studies: designs against the given shapes, Pareto fronts; robot motions

_LEVEL = {"C0": 0, "C1": 1, "C2": 2}
_DESIGN_COLS = ("n", "a", "n_v", "a_v", "t_s", "overshoot", "j_peak", "a_peak", "continuity",
                "v_end", "optimal_path_ratio", "toppra_path_ratio")


def _dominating(front: pd.DataFrame, ref: pd.Series, objectives: list[str]) -> pd.Series | None:
    """The front point that dominates ``ref`` on ``objectives`` with the largest smallest
    relative margin, or None."""
    F = front[objectives].to_numpy(float)
    r = ref[objectives].to_numpy(float)
    dom = np.all(F <= r, axis=1) & np.any(F < r, axis=1)
    if not dom.any():
        return None
    with np.errstate(invalid="ignore", divide="ignore"):
        margin = np.min((r - F) / np.maximum(np.abs(r), 1e-12), axis=1)
    k = np.flatnonzero(dom)[np.argmax(np.where(dom, margin, -np.inf)[dom])]
    return front.iloc[k]


def _designs(run: Run) -> Section | None:
    """Design studies (single joint): each problem's reference, best design and front."""
    df = run.df
    if "role" not in df or "joint" in df:
        return None
    blocks: list = [Text(
        "Each problem's shapes were designed for the goals of its `[design]` table "
        "(`pipeline.design`): closed-form rules where a goal fixes parameters (C1, C2 at t_v; "
        "rest at t_s), differential evolution or NSGA-II over the rest, every candidate "
        "pole-free by construction. Continuity is the class measured on the final trajectory "
        "(jumps at most 1e-4 of the peak count as zero), so a C1 design can measure C2. "
        "`reference` rows are the shapes given in the study (the article's). Peak jerk and "
        "peak acceleration are taken on each side of t_v: a C0 trajectory's velocity jump (an "
        "unbounded acceleration) and a C1 trajectory's acceleration jump are not in them, so "
        "compare peaks within one continuity class; across classes the higher class is the "
        "smoother motion even with a larger peak.")]
    rows, figs, shown = [], [], set()
    for pid, g in df.groupby("problem_id", sort=False):
        first = g.iloc[0]
        best = g[g["role"] == "design"]
        ref = g[g["role"] == "reference"]
        label = first.get("label", "") or pid
        if len(ref):  # the same shapes under other goals: shown once
            key = (label, *ref[list(INPUTS)].iloc[0].tolist())
            ref = ref.iloc[:0] if key in shown else ref
            shown.add(key)
        for role, part in (("reference", ref), ("design", best)):
            if len(part):
                r = part.iloc[0]
                goals = "as given" if role == "reference" else _goal_text(first)
                rows.append({"problem": label, "goals": goals, "role": role,
                             "status": r["design_status"] if role == "design" else "",
                             **{c: r[c] for c in _DESIGN_COLS if c in g}})
        if len(best) and best["design_status"].iloc[0] != "optimal":
            blocks.append(Text(f"**{label}, {_goal_text(first)}: infeasible.** "
                               + str(best["design_message"].iloc[0])))
    table = pd.DataFrame(rows)
    blocks.append(Table(_cells(table), "References and best designs (for a front: the point "
                                       "with the smallest first objective)"))
    if "front_index" in df and df["role"].eq("front").any():
        blocks += _against_reference(df)
        figs.append(Figure("design-fronts", _png(_fronts_figure(df)),
                           "Pareto fronts per problem and continuity class (log scales); stars: "
                           "the reference shapes, at their measured continuity."))
    return Section("Designs", "designs", blocks + figs)


def _goal_text(r) -> str:
    parts = [f"continuity {r['design_continuity']}"]
    if r["design_rest"] != "none":
        parts.append(f"rest {r['design_rest']}")
    if bool(r["design_no_overshoot"]):
        parts.append("no overshoot")
    parts += [f"{k} ≤ {r[f'design_{k}']:g}" for k in ("v_max", "a_max", "j_max")
              if np.isfinite(float(r[f"design_{k}"]))]
    what = str(r["design_objective"]).replace(",", " vs ")
    return ", ".join(parts) + ("; front of " if "," in str(r["design_objective"])
                               else "; minimise ") + what


def _against_reference(df: pd.DataFrame) -> list:
    """Per reference: the front point dominating it at its own continuity and at C2."""
    out, rows = [], []
    refs = df[df["role"] == "reference"].drop_duplicates(subset=["label", *INPUTS])
    for _, ref in refs.iterrows():
        same = df[(df["label"] == ref["label"]) & (df["role"] == "front")]
        for _, g in same.groupby("problem_id", sort=False):
            level = g["design_continuity"].iloc[0]
            if _LEVEL.get(level, -1) < _LEVEL.get(ref["continuity"], 0):
                continue
            objectives = str(g["design_objective"].iloc[0]).split(",")
            dom = _dominating(g, ref, objectives)
            row = {"problem": ref["label"], "design continuity": level,
                   "reference continuity": ref["continuity"],
                   **{f"reference {k}": ref[k] for k in objectives}}
            if dom is None:
                x, y = objectives[:2]
                near = g[g[x] <= ref[x]]
                why = (f"; at {x} ≤ the reference's the front's lowest {y} is "
                       f"{fmt(near[y].min())}" if len(near) else
                       f"; every front point has more {x}")
                row.update({f"design {k}": np.nan for k in objectives},
                           result=f"none of {len(g)} front points dominates" + why)
            else:
                row.update({f"design {k}": dom[k] for k in objectives},
                           **{f"design {k}": dom[k] for k in ("n", "a", "n_v", "a_v")},
                           result="dominates")
            rows.append(row)
    if rows:
        t = pd.DataFrame(rows)
        out.append(Table(_cells(t), "Designs that dominate the reference shapes (all "
                                    "objectives no worse, one better) at the same or a higher "
                                    "continuity class: the one with the largest smallest "
                                    "relative margin"))
    return out


def _fronts_figure(df: pd.DataFrame) -> MplFigure:
    labels = list(dict.fromkeys(df["label"]))
    fig = MplFigure(figsize=(4.2 * len(labels), 3.6))
    colors = {"C0": "#d95f02", "C1": "#1b9e77", "C2": "#7570b3"}
    for k, label in enumerate(labels):
        ax = fig.add_subplot(1, len(labels), k + 1)
        d = df[df["label"] == label]
        objectives = str(d["design_objective"].iloc[0]).split(",")[:2]
        x, y = objectives
        for level, g in d[d["role"] == "front"].groupby("design_continuity"):
            xs = np.maximum(g[x].to_numpy(float), 1e-12)
            ax.plot(xs, g[y], "o", ms=3, color=colors.get(level, "gray"), label=f"front {level}")
        ref = d[d["role"] == "reference"]
        if len(ref):
            r = ref.iloc[0]
            ax.plot(max(float(r[x]), 1e-12), r[y], "*", ms=14, color="black",
                    label=f"reference ({r['continuity']})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(str(label))
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _motion_figure(g: pd.DataFrame) -> MplFigure | None:
    """Joint positions and |v| / v_max of one motion: the design and toppra on the same path."""
    from .baselines.retime import retime_joint_path
    from .motion import joint_path

    if not g["status"].eq("exact").all():
        return None
    first = g.iloc[0]
    t_s = float(first["t_s"])
    v_max, a_max = g["joint_v_max"].to_numpy(float), g["joint_a_max"].to_numpy(float)
    s, Q, dQ = joint_path(g[list(INPUTS)].to_dict("records"), float(first["t_v"]), t_s)
    t, Y = s * t_s, np.stack([Q, dQ / t_s])  # the path is the design itself, s = t / t_s
    tp = retime_joint_path(s, Q, dQ, v_max, a_max)
    if tp.status == "ok":
        tt = np.linspace(0.0, tp.duration, 400)
        Z = tp.evaluate(tt, order=1)
    fig = MplFigure(figsize=(11, 3.6))
    ax_q, ax_v = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for j in range(len(g)):
        color = f"C{j % 10}"
        name = str(g["joint_name"].iloc[j])
        ax_q.plot(t, Y[0, j], color=color, label=name)
        ax_v.plot(t, np.abs(Y[1, j]) / v_max[j], color=color)
        if tp.status == "ok":
            ax_q.plot(tt, Z[0, j], color=color, ls="--", lw=0.9)
            ax_v.plot(tt, np.abs(Z[1, j]) / v_max[j], color=color, ls="--", lw=0.9)
    ax_q.set_xlabel("t (s)")
    ax_q.set_ylabel("position")
    ax_v.set_xlabel("t (s)")
    ax_v.set_ylabel("|v| / v_max")
    ax_v.axhline(1.0, color="black", lw=0.8)
    ax_q.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _robot(run: Run) -> Section | None:
    """Robot studies: per motion, each joint's design against its limits; multi-DOF toppra."""
    df = run.df
    if "joint" not in df:
        return None
    blocks: list = [Text(
        "One row per joint. All joints share t_v and t_s; with `minimize = \"t_s\"` the slowest "
        "joint's shortest feasible t_s sets the motion's and the other joints are designed again "
        "there for the lowest peak jerk. The ratios are peak over the joint's limit (hard "
        "goals, ≤ 1). toppra retimes the same joint-space path under the same per-joint |v|, "
        "|a| limits (no jerk limit); the lower bound is the slowest joint's exact 1-DOF optimum "
        "along the path. The C1 and rest rules need t_v > 1 and t_s > 1 (the method is not "
        "time-unit invariant), which can bound t_s before any joint limit does.")]
    for pid, g in df.groupby("problem_id", sort=False):
        first = g.iloc[0]
        t = pd.DataFrame({
            "joint": g["joint_name"], "q0": g["q0"], "via": g["via"], "final": g["final"],
            "n": g["n"], "a": g["a"], "n_v": g["n_v"], "a_v": g["a_v"],
            "|v|/v_max": g["v_peak"] / g["joint_v_max"],
            "|a|/a_max": g["a_peak"] / g["joint_a_max"],
            "|j|/j_max": g["j_peak"] / g["joint_j_max"], "continuity": g["continuity"],
            "status": g["design_status"]})
        summary = (f"**Motion `{pid}`** ({_goal_text(first)}): t_v = {fmt(first['t_v'])} s, "
                   f"t_s = {fmt(first['t_s'])} s"
                   + (f" (slowest joint: {first['slowest_joint']})" if first["slowest_joint"]
                      else "")
                   + f"; toppra multi-DOF T* = {fmt(first['robot_toppra_duration'])} s "
                   f"({first['robot_toppra_status']}), t_s / T* = "
                   f"{fmt(first['robot_toppra_ratio'])}; lower bound "
                   f"{fmt(first['robot_lower_bound'])} s.")
        blocks += [Text(summary), Table(_cells(t), f"Joint designs of motion {pid}")]
        fig = _motion_figure(g)
        if fig is not None:
            blocks.append(Figure(f"motion-{pid}", _png(fig),
                                 f"Motion {pid}: each joint's position and |velocity| / v_max, "
                                 "the homotopy design (solid) and toppra's time-optimal "
                                 "retiming of the same path (dashed)."))
        bad = g[g["design_status"] != "optimal"]
        if len(bad):
            blocks.append(Text("Infeasible: " + str(bad["design_message"].iloc[0])))
    return Section("Robot motions", "robot", blocks)


def build_sections(run: Run) -> list[Section]:
    """Every section that applies to the run, in report order."""
    with matplotlib.rc_context(STYLE), np.errstate(invalid="ignore", divide="ignore"):
        parts = [_overview(run), _reproduction(run), _article_figures(run), _limits(run),
                 _designs(run), _robot(run), _convergence(run), _sweeps(run), _failures(run),
                 _recordings(run)]
    return [s for s in parts if s is not None]


def _title(run: Run) -> str:
    return f"Study report: {run.name}"


_INLINE = re.compile(r"`([^`]+)`|\*\*([^*]+)\*\*")


def _inline_html(text: str) -> str:
    out, last = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        if m.group(1) is not None:
            out.append(f"<code>{html.escape(m.group(1))}</code>")
        else:
            out.append(f"<strong>{html.escape(m.group(2))}</strong>")
        last = m.end()
    out.append(html.escape(text[last:]))
    return "".join(out)


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.frame.columns)
    body = []
    for k, row in enumerate(t.frame.itertuples(index=False)):
        cls = f' class="{html.escape(t.row_classes[k])}"' if t.row_classes else ""
        body.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row)
                    + "</tr>")
    cap = f"<caption>{_inline_html(t.caption)}</caption>" if t.caption else ""
    return (f'<div class="table"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")


def _block_html(b) -> str:
    if isinstance(b, Text):
        return f"<p>{_inline_html(b.text)}</p>"
    if isinstance(b, Heading):
        return f"<h3>{html.escape(b.text)}</h3>"
    if isinstance(b, Code):
        return f"<pre><code>{html.escape(b.text)}</code></pre>"
    if isinstance(b, Table):
        return _table_html(b)
    if isinstance(b, Figure):
        data = base64.b64encode(b.png).decode("ascii")
        return (f'<figure id="fig-{html.escape(b.name)}"><img src="data:image/png;base64,{data}" '
                f'alt="{html.escape(b.alt or b.name)}"><figcaption>{_inline_html(b.caption)}'
                "</figcaption></figure>")
    raise TypeError(f"unknown block {type(b).__name__}")


CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
 max-width:1180px;margin:2em auto;padding:0 1.2em;color:#1d1d1f;line-height:1.45}
h1{font-size:1.9em;margin-bottom:.2em}h2{border-bottom:2px solid #e3e3e3;padding-bottom:.2em;
 margin-top:2em}h3{margin-top:1.6em}
nav{background:#f6f8fa;border:1px solid #e1e4e8;border-radius:6px;padding:.5em 1em}
nav a{margin-right:1.2em;text-decoration:none;color:#0b62a3}
.table{overflow-x:auto;margin:1em 0}
table{border-collapse:collapse;font-size:.88em;font-variant-numeric:tabular-nums}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #d8dde3;padding:.28em .6em;text-align:left;vertical-align:top}
th{background:#f0f3f6}tbody tr:nth-child(even){background:#fafbfc}
tr.ok td{background:#e7f5e9}tr.bad td{background:#fdeaea}
figure{margin:1.2em 0}img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#444;margin-top:.3em}
code{font-family:ui-monospace,"SFMono-Regular",Menlo,Consolas,monospace;font-size:.92em;
 background:#f3f4f6;padding:.05em .3em;border-radius:3px}
pre{background:#f6f8fa;border:1px solid #e1e4e8;border-radius:6px;padding:.8em;overflow-x:auto}
pre code{background:none;padding:0}
"""


def render_html(title: str, sections: list[Section]) -> str:
    """One self-contained HTML document (inline CSS, figures as data URIs, no scripts)."""
    nav = "".join(f'<a href="#{s.anchor}">{html.escape(s.title)}</a>' for s in sections)
    body = []
    for s in sections:
        body.append(f'<section id="{s.anchor}"><h2>{html.escape(s.title)}</h2>')
        body += [_block_html(b) for b in s.blocks]
        body.append("</section>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><nav>{nav}</nav>\n" + "\n".join(body)
            + "\n</body></html>\n")


def _md_cell(v: str) -> str:
    return str(v).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of string cells (no ``tabulate`` needed)."""
    head = "| " + " | ".join(_md_cell(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(_md_cell(v) for v in row) + " |"
            for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


def _block_md(b, figures_dir: str) -> str:
    if isinstance(b, Text):
        return b.text
    if isinstance(b, Heading):
        return f"### {b.text}"
    if isinstance(b, Code):
        return f"```sh\n{b.text}\n```"
    if isinstance(b, Table):
        cap = f"**{b.caption}**\n\n" if b.caption else ""
        return cap + markdown_table(b.frame)
    if isinstance(b, Figure):
        return f"![{b.alt or b.name}]({figures_dir}/{b.name}.png)\n\n*{b.caption}*"
    raise TypeError(f"unknown block {type(b).__name__}")


def render_markdown(title: str, sections: list[Section], figures_dir: str = "figures") -> str:
    """The same report in Markdown; figures referenced as ``figures_dir/<name>.png``."""
    out = [f"# {title}", ""]
    out += [f"- [{s.title}](#{s.anchor})" for s in sections]
    for s in sections:
        out += ["", f'<a id="{s.anchor}"></a>', "", f"## {s.title}", ""]
        for b in s.blocks:
            out += [_block_md(b, figures_dir), ""]
    return "\n".join(out).rstrip() + "\n"


def _figures(sections: list[Section]) -> list[Figure]:
    return [b for s in sections for b in s.blocks if isinstance(b, Figure)]


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write_figures(out: Path, figures: list[Figure]) -> Path:
    """Write the PNGs to a hidden directory, then swap it in for ``figures/``."""
    final = out / "figures"
    tmp = out / f".figures.{os.getpid()}.tmp"
    old = out / f".figures.{os.getpid()}.old"
    shutil.rmtree(tmp, ignore_errors=True)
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
    _write_atomic(out / "report.md", md)
    _write_atomic(out / "index.html", page)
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


if __name__ == "__main__":
    raise SystemExit(main())
