"""Series names: the short name of a case within its study (the ``series`` column).

A case is named by its label if it has one, else by the inputs that vary across the study
(``n=3 a_v=0.5``: values with 4 significant digits, more only where 4 would not tell two values
of the study apart, in :data:`pipeline.core.domain.INPUTS` order), else by the first 8 characters of
its case id.  A labelled case also names the inputs that vary among the cases sharing its label
(a label crossed with an axis: ``fig8 n=12.65``), and every case names the varied solver,
limits and design values after them (``method=fixed-point``), so that names stay apart.

The plan (which columns, how many digits) is made once from the whole study
(:func:`series_plan`); :func:`series_names` applies it to any rows, vectorized.  Names are
for people and the viewer: they do not enter the case ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import reduce

import numpy as np
import pandas as pd

from ..core.domain import INPUTS
from .schema import TIME_UNIT

__all__ = ["SeriesPlan", "series_plan", "series_names", "DIGITS", "ID_CHARS"]

#: Significant digits of a value in a name (more where the study needs them to tell values apart).
DIGITS = 4
#: Characters of the case id that name a case when nothing varies.
ID_CHARS = 8
#: Columns of the other table that never name a case (the robot's joints are its rows).
_SILENT = ("robot", "joints")


@dataclass(frozen=True)
class SeriesPlan:
    """How to name a study's cases: ``(column, shown key, digits)`` per part.

    Attributes
    ----------
    unlabelled : tuple
        The inputs that vary across the study (digits None for text columns).
    labelled : tuple
        The inputs that vary among the cases that share a label.
    others : tuple
        The solver, limits and design values that vary across the study.
    """

    unlabelled: tuple = ()
    labelled: tuple = ()
    others: tuple = ()


def _values(col) -> np.ndarray:
    """A study column as a flat array (``(codes, values)`` columns expanded)."""
    if isinstance(col, tuple):
        codes, values = col
        return np.asarray(values)[codes]
    return np.asarray(col)


def _numeric(v: np.ndarray) -> bool:
    return v.dtype.kind in "fiu"


def _varies(v: np.ndarray) -> bool:
    """More than one value (NaN is one value; -0.0 equals 0.0)."""
    if v.size < 2:
        return False
    if v.dtype.kind == "f":
        nan = np.isnan(v)
        if nan.any():
            return not nan.all()
        return bool(v.min() != v.max())
    if _numeric(v) or v.dtype.kind == "b":
        return bool(v.min() != v.max())
    return len(pd.unique(v.astype(object))) > 1


def _text(v, digits: int | None) -> str:
    if isinstance(v, bool | np.bool_):
        return str(bool(v)).lower()
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return "none" if np.isnan(v) else f"{float(v) + 0.0:.{digits or DIGITS}g}"
    return str(v)


def _rounded(u: np.ndarray, d: int) -> np.ndarray:
    """Finite nonzero ``u`` at ``d`` significant digits as (decimal exponent, integer mantissa)
    rows: equal rows are equal ``%.{d}g`` texts (ties aside), vectorized.  The scale
    ``10 ** (d - 1 - mag)`` is applied as two powers of at most ~1e170 each: as one divisor
    ``10 ** (mag - d + 1)`` it is 0 for 5e-324 (10 ** -327 at 4 digits), and a subnormal, short of
    digits, below ~1e-292 at 17."""
    mag = np.floor(np.log10(np.abs(u)))
    e = d - 1 - mag
    half = np.floor(e / 2)
    q = np.round(u * 10.0 ** half * 10.0 ** (e - half))
    up = np.abs(q) >= 10.0 ** d  # 9.99996 -> 10.00: the next decade
    q, mag = np.where(up, np.round(q / 10.0), q), np.where(up, mag + 1, mag)
    return np.stack([mag, q], axis=1)


def _digits(v: np.ndarray) -> int | None:
    """The fewest significant digits (at least :data:`DIGITS`) that keep the distinct values
    of a numeric column apart; None for a text column."""
    if v.dtype.kind != "f":
        return None
    u = pd.unique(v + 0.0)
    u = u[np.isfinite(u) & (u != 0)]  # none and 0 are texts of their own
    for d in range(DIGITS, 17):
        if len(np.unique(_rounded(u, d), axis=0)) == len(u):
            return d
    return 17


def _within_labels(v: np.ndarray, labels: np.ndarray) -> bool:
    """Whether ``v`` takes more than one value among the cases of some (non-empty) label."""
    keep = labels != ""
    if not keep.any():
        return False
    frame = pd.DataFrame({"label": labels[keep], "v": v[keep] + 0.0 if v.dtype.kind == "f"
                          else v[keep]})
    return bool(frame.groupby("label", sort=False)["v"].nunique(dropna=False).max() > 1)


def series_plan(inputs: dict, others: dict) -> SeriesPlan:
    """The naming plan of a study from its input table and its other table (columns as arrays
    or ``(codes, values)``; a case table's columns work too, :func:`plan_of`)."""
    labels = _values(inputs["label"]).astype(object) if "label" in inputs else None
    unlabelled, labelled = [], []
    vias = [c for c in inputs if c not in INPUTS and c[:1] in "vtna" and c[-1:].isdigit()]
    for k in (*INPUTS, TIME_UNIT, *vias):
        if k not in inputs:
            continue
        v = _values(inputs[k])
        if not _varies(v):
            continue
        part = (k, k, _digits(v))
        unlabelled.append(part)
        if labels is not None and _within_labels(v, labels):
            labelled.append(part)
    rest = []
    for c, col in others.items():
        v = _values(col)
        if c not in _SILENT and c not in inputs and _varies(v):
            rest.append((c, c.removeprefix("design_"), _digits(v) if _numeric(v) else None))
    return SeriesPlan(tuple(unlabelled), tuple(labelled), tuple(rest))


def plan_of(cases: pd.DataFrame, other_columns) -> SeriesPlan:
    """:func:`series_plan` of a whole case table (e.g. an old run's results, all its cases):
    ``other_columns`` are the non-input columns that may name a case."""
    inputs = {c: cases[c].to_numpy() for c in ("label", *INPUTS, TIME_UNIT) if c in cases}
    return series_plan(inputs, {c: cases[c].to_numpy() for c in other_columns if c in cases})


def _part(frame: pd.DataFrame, column: str, key: str, digits) -> np.ndarray:
    """``key=value`` of every row, each distinct value formatted once."""
    v = frame[column].to_numpy()
    codes, uniques = pd.factorize(v + 0.0 if v.dtype.kind == "f" else v, use_na_sentinel=False)
    texts = np.array([f"{key}={_text(u, digits)}" for u in np.asarray(uniques).tolist()], object)
    return texts[codes]


def _joined(frame: pd.DataFrame, parts) -> np.ndarray | None:
    arrays = [_part(frame, *p) for p in parts]
    return reduce(lambda a, b: a + " " + b, arrays) if arrays else None


def series_names(plan: SeriesPlan, frame: pd.DataFrame) -> np.ndarray:
    """The ``series`` of every row of ``frame`` (a case table: ``case_id``, ``label``, the
    inputs and the plan's other columns), as an object array."""
    n = len(frame)
    labels = (frame["label"].fillna("").astype(str).to_numpy(object) if "label" in frame
              else np.full(n, "", object))
    plain = _joined(frame, plan.unlabelled)
    extra = _joined(frame, plan.labelled)
    others = _joined(frame, plan.others)
    named = labels if extra is None else labels + " " + extra
    out = np.where(labels != "", named, plain if plain is not None else "")
    if others is not None:
        out = np.where(out != "", out + " " + others, others)
    ids = frame["case_id"].astype(str).str.slice(0, ID_CHARS).to_numpy(object)
    return np.where(out != "", out, ids).astype(object)
