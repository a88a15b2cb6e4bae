"""A run directory loaded for the report: manifest, results table, study, kind, recordings.

The report's sections follow the run's stated kind (``manifest.json``'s ``"kind"``, else the
re-parsed study's); only runs older than that field are classified here from their columns.
"""

from __future__ import annotations

import re
import shlex
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from ..baselines.registry import BASELINES
from ..core.domain import INPUTS
from ..errors import ReportError, one_line
from ..rundir import (
    MANIFEST,
    RECORDINGS,
    SHARDS,
    describe_problems,
    read_manifest,
    read_results,
    run_problems,
)
from ..study import parse_study
from ..study.series import plan_of, series_names
from ..study.solvers import SOLVERS, one_per_case
from ..study.vias import components, via_count

__all__ = ["Run", "load_run", "OK_STATUS", "PROFILE_INPUTS", "profile_inputs", "via_points", "fig_num",
           "figure_cases", "varying_inputs", "case_columns", "view_cmd", "NAMING_COLUMNS",
           "rate_columns", "rates", "largest_rate", "one_per_case", "case_words", "SOLVERS"]

OK_STATUS = ("exact", "converged")
#: Columns :func:`pipeline.run.cases.case_profiles` needs.
PROFILE_INPUTS = ("case_id", "label", *INPUTS, "method", "tol", "max_iter", "s_v0", "samples",
                  "v_max", "a_max", "j_max")


def profile_inputs(df: pd.DataFrame) -> list[str]:
    """:data:`PROFILE_INPUTS`, ``time_unit`` where the run has one (a design's scale), and for a
    run of ``k > 1`` via points their columns ``via_0 .. a_v_<k-1>`` (without them a case
    would be solved as point-to-point)."""
    unit = ["time_unit"] if "time_unit" in df.columns else []
    return [*PROFILE_INPUTS, *unit, *components(via_count(df.columns))]


def via_points(r: dict) -> list[tuple[float, float]]:
    """A results row's waypoints between q0 and S_f as ``(t_i, theta_i)``: the ``k`` of a
    ``k > 1`` run (``t_v_j``, ``via_j``), else ``(t_v, via)``, none point-to-point."""
    k = via_count(r)
    pairs = ([(r[f"t_v_{j}"], r[f"via_{j}"]) for j in range(k)] if k
             else [(r.get("t_v", np.nan), r.get("via", np.nan))])
    return [(float(t), float(q)) for t, q in pairs if np.isfinite(q)]


def rate_columns(df) -> list[str]:
    """The columns of the contraction rates: ``r_0 .. r_<k-1>`` of a ``k > 1`` run (one per
    via point, docs/model.md section 13), else ``r``."""
    k = via_count(df.columns)
    return [f"r_{j}" for j in range(k)] if k else ["r"]


def rates(df: pd.DataFrame) -> np.ndarray:
    """Every row's rates ``(N, k)`` (:func:`rate_columns`; ``k = 1`` for ``r``, NaN point to
    point)."""
    return np.stack([df[c].to_numpy(float) for c in rate_columns(df)], axis=1)


def largest_rate(df: pd.DataFrame) -> np.ndarray:
    """``max_j r_j`` of every row, the iteration's asymptotic rate (its spectral radius: it
    converges iff below 1, docs/model.md section 13); ``r`` itself for one via point."""
    return rates(df).max(axis=1)  # NaN where a rate is (point to point, a failed case)


#: Columns besides the inputs that may name a case of a run without a ``series`` column.
NAMING_COLUMNS = ("method", "tol", "max_iter", "s_v0", "samples", "v_max", "a_max", "j_max")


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
        The results table in case order; ``series`` (each case's short name within its study,
        :mod:`pipeline.study.series`) is always filled.
    study : pipeline.study.Study or None
        Re-parsed from the manifest's study text (None when that fails).
    recordings : list of Path
    kind : str
        One of :data:`pipeline.study.KINDS`: what the run is, which decides its sections.
    """

    path: Path
    name: str
    manifest: dict
    df: pd.DataFrame
    study: object | None
    recordings: list
    kind: str

    @cached_property
    def study_cases(self) -> pd.DataFrame | None:
        """The re-parsed study's case table (None without a study), expanded once."""
        return self.study.cases() if self.study is not None else None

    @property
    def baselines(self) -> list[str]:
        """Baselines that have columns in the results, in the registry's order."""
        return [b for b in BASELINES if f"{b}_status" in self.df.columns]


def _run_hint(path: Path, manifest: dict | None) -> str:
    """What to run first: the study file the manifest names (as given, else its absolute
    path where that is the one found from here); without a manifest, a study file here or in
    studies/ whose ``name`` is the run's, else a placeholder (never a guessed path)."""
    m = manifest or {}
    name = m.get("study") or path.name
    given, absolute = m.get("study_file"), m.get("study_path")
    study_file = (given if given and (Path(given).is_file() or not absolute
                                      or not Path(absolute).is_file()) else absolute)
    study_file = study_file or _study_named(str(name))
    if study_file is None:
        return (f"run `python -m pipeline run STUDY.toml` first, with the study file whose "
                f"name is {name!r}")
    return f"run `python -m pipeline run {shlex.quote(str(study_file))}` first"


def _study_named(name: str) -> str | None:
    """A study file in the working directory or studies/ whose ``name`` is ``name``."""
    for f in [*sorted(Path().glob("*.toml")), *sorted(Path("studies").glob("*.toml"))]:
        try:
            if tomllib.loads(f.read_text(encoding="utf-8")).get("name") == name:
                return str(f)
        except (OSError, ValueError):  # unreadable or not TOML (TOMLDecodeError, UnicodeError)
            continue
    return None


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
    try:
        manifest = read_manifest(path)
    except (OSError, ValueError) as err:  # JSON and UTF-8 decoding errors are ValueErrors
        raise ReportError(f"{manifest_path}: unreadable: {one_line(err)}") from None
    if manifest is None:
        raise ReportError(f"{path}: no {MANIFEST} ({_run_hint(path, None)})")
    if not isinstance(manifest, dict):
        raise ReportError(f"{manifest_path}: not a JSON object")
    shards = path / SHARDS
    if not shards.is_dir() or not any(shards.glob("*.parquet")):
        raise ReportError(f"{path}: no {SHARDS} ({_run_hint(path, manifest)})")
    problems = run_problems(path, manifest)  # every chunk of the manifest, with its columns
    if problems:
        raise ReportError(describe_problems(path, problems, manifest["n_chunks"]))
    try:
        df = read_results(path)
    except Exception as err:  # pyarrow raises many types for a damaged shard
        raise ReportError(f"{shards}: unreadable: {one_line(err)}") from None
    missing = [c for c in ("case_id", "status", *INPUTS) if c not in df.columns]
    if missing:
        raise ReportError(f"{shards}: not a results table (no column {', '.join(missing)})")
    if "label" not in df.columns:
        df["label"] = ""
    df["label"] = df["label"].fillna("").astype(str)
    name = str(manifest.get("study") or path.name)
    study = _parse_study(manifest)
    kind = manifest.get("kind") or (study.kind if study is not None else _old_kind(name, df))
    run = Run(path=path, name=name, manifest=manifest, df=df, study=study,
              recordings=sorted((path / RECORDINGS).glob("*.rrd")), kind=str(kind))
    df["series"] = _series(run)
    return run


def _series(run: Run) -> pd.Series:
    """Each row's series name: the results' own, else the re-parsed study's (runs from before
    the column), else named from the table itself."""
    df = run.df
    if "series" in df and not pd.api.types.is_numeric_dtype(df["series"]):
        own = df["series"].fillna("").astype(str)
        if own.ne("").all():
            return own
    if run.study is not None and run.kind not in ("design", "robot"):  # rows are cases
        names = df["case_id"].map(run.study_cases.set_index("case_id")["series"])
        if names.notna().all():
            return names.astype(str)
    return pd.Series(series_names(plan_of(df, NAMING_COLUMNS), df), index=df.index, dtype=object)


def _parse_study(manifest: dict):
    text = manifest.get("study_text")
    if not text:
        return None
    try:
        return parse_study(tomllib.loads(text), manifest.get("study_file") or "study.toml",
                           text=text, invalid=manifest.get("grid_invalid"))
    except Exception:  # an old or edited study format: the report goes on without axes
        return None


def _old_kind(name: str, df: pd.DataFrame) -> str:
    """The kind of a run whose manifest does not state one and whose study does not parse,
    read from its columns (the one place the report looks at columns for this)."""
    if "joint" in df:
        return "robot"
    if "role" in df:
        return "design"
    if "limits_status" in df:
        return "limits"
    if name == "paper" or df["label"].map(fig_num).notna().any():
        return "paper"
    return "cases"


# ---------------------------------------------------------------------------------------------
# Questions the sections ask of the results table


def fig_num(label: str) -> int | None:
    """The figure number of an article label ``fig<k>``, else None."""
    m = re.fullmatch(r"fig(\d+)", label.strip().lower())
    return int(m.group(1)) if m else None


def figure_cases(df: pd.DataFrame) -> pd.DataFrame:
    """One row per article figure label: the closed-form case (else the first solved one)."""
    d = df[df["label"].map(fig_num).notna()].copy()
    if d.empty:
        return d
    d["_fig"] = d["label"].map(fig_num)
    d["_pref"] = np.where(d["method"].eq("closed-form"), 0,
                          np.where(d["status"].isin(OK_STATUS), 1, 2))
    d = d.sort_values(["_fig", "_pref"], kind="stable").drop_duplicates("label")
    return d.drop(columns=["_fig", "_pref"])


#: What the report counts a kind's cases as (singular, plural): a paper run's are figures.
CASE_WORDS = {"paper": ("figure", "figures")}


def case_words(run) -> tuple[str, str]:
    """What the report calls one case of ``run`` and several."""
    return CASE_WORDS.get(run.kind, ("case", "cases"))


def varying_inputs(df: pd.DataFrame) -> list[str]:
    """The inputs (and ``method``) that take more than one value in the run; with ``k`` via
    points their columns ``via_0 .. a_v_<k-1>`` stand for the NaN ``via, t_v, n_v, a_v``."""
    cols = [c for c in (*INPUTS, *components(via_count(df.columns)), "method") if c in df.columns]
    return [c for c in cols if df[c].astype(str).nunique() > 1]


def case_columns(df: pd.DataFrame) -> list[str]:
    """``case_id``, ``label`` when used, and the inputs that vary across the run."""
    cols = ["case_id"]
    if df["label"].ne("").any():
        cols.append("label")
    return cols + varying_inputs(df)


def _default_dir(run: Run) -> bool:
    try:
        return run.path.resolve() == (Path.cwd() / "data" / run.name).resolve()
    except OSError:
        return False


def view_cmd(run: Run, extra: str = "") -> str:
    """The ``python -m pipeline view`` command line that opens this run's recordings."""
    out = "" if _default_dir(run) else f" --data {shlex.quote(str(run.path))}"
    return f"python -m pipeline view {shlex.quote(run.name)}{out}" + (f" {extra}" if extra else "")
