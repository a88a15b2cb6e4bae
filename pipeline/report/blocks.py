"""The report's block model: what a section holds, built once and rendered twice.

A report is a list of :class:`Section` objects, each a title, an anchor and blocks (text,
sub-headings, code, tables of formatted cells, PNG figures); :mod:`pipeline.report.render`
turns the same list into HTML and Markdown, so the two files cannot drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

__all__ = ["Text", "Heading", "Code", "Table", "Figure", "Section", "fmt", "fmt_peak", "cells",
           "short", "UNBOUNDED", "UNBOUNDED_NOTE"]

#: How an infinite peak reads: the derivative below it jumps (a velocity jump: unbounded |a|;
#: an acceleration jump: unbounded |j|).
UNBOUNDED = "unbounded"
#: The sentence a table with such a peak carries.
UNBOUNDED_NOTE = ('A peak reads "unbounded" where the derivative below it jumps (at a via '
                  "time, or a planner's switch): a velocity jump has unbounded |a|, an "
                  "acceleration jump unbounded |j|; the continuity column says which.")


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


def fmt_peak(x, digits: int = 4) -> str:
    """A peak's cell: :func:`fmt`, and :data:`UNBOUNDED` for an infinite peak."""
    if isinstance(x, float | np.floating) and math.isinf(x) and x > 0:
        return UNBOUNDED
    return fmt(x, digits)


def is_peak(column) -> bool:
    """A column of peaks (``j_peak``, ``williams_a_peak``, ``"peak |j| (deg/s³)"``)."""
    return "peak" in str(column)


def cells(df: pd.DataFrame, digits: int = 4) -> pd.DataFrame:
    """Every cell of ``df`` formatted with :func:`fmt` (:func:`fmt_peak` in columns of
    peaks)."""
    out = df.copy().astype(object)
    for c in out.columns:
        f = fmt_peak if is_peak(c) else fmt
        out[c] = [f(v, digits) for v in df[c].tolist()]
    return out


def short(s: str, n: int) -> str:
    """``s`` on one line, cut to ``n`` characters with an ellipsis."""
    s = " ".join(str(s).split())
    return s if len(s) <= n else s[: n - 1] + "…"
