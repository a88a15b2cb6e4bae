"""The via points of a design problem: one (the article's) or ``k`` (docs/model.md, section 13).

A problem gives ``via`` and ``t_v`` as numbers (one via point) or as sequences of ``k``.  A
sequence of one is the one-via problem itself, so that ``k = 1`` takes exactly the article's code
path.  With ``k >= 2`` the via inputs of candidates are arrays ``(K, k)``; a design's inputs are
lists (``pipeline.solve(**best)`` takes them as they are), a front's are flat columns named as
a study's (``via_0 .. a_v_<k-1>``).
"""

from __future__ import annotations

import numpy as np

from ..core.domain import VIA_INPUTS

__all__ = ["column", "columns", "via_count", "row_count", "batch_count", "row", "gather", "flatten"]


def column(key: str, j: int) -> str:
    """The flat column of entry ``j`` of via input ``key`` (a study's naming): ``t_v_1``."""
    return f"{key}_{j}"


def columns(k: int) -> list[str]:
    """Every flat column of ``k`` via points, by via input then index."""
    return [column(key, j) for key in VIA_INPUTS for j in range(k)]


def via_count(problem: dict) -> int:
    """``k`` of a problem: 0 for one via point given as numbers (the article's path), else the
    length of its ``via`` sequence."""
    return 0 if np.ndim(problem["via"]) == 0 else len(problem["via"])


def row_count(case) -> int:
    """``k`` of a study's case (a mapping with the flat columns ``via_0 ..``; 0 without)."""
    k = 0
    while column("via", k) in case:
        k += 1
    return k


def batch_count(p: dict) -> int:
    """``k`` of arrays of candidates: 0 for via inputs ``(K,)``, ``k`` for ``(K, k)``."""
    return 0 if np.ndim(p["via"]) == 1 else np.shape(p["via"])[1]


def row(p: dict, i: int) -> dict:
    """Candidate ``i`` of arrays of candidates as plain values: floats, and lists of ``k`` for
    the via inputs of ``(K, k)`` arrays."""
    return {key: (float(v[i]) if v.ndim == 1 else [float(x) for x in v[i]])
            for key, v in ((key, np.asarray(v)) for key, v in p.items())}


def flatten(p: dict) -> dict:
    """``p`` with its ``(K, k)`` via arrays as flat columns ``(K,)`` (:func:`column`)."""
    out = {}
    for key, v in p.items():
        v = np.asarray(v)
        if v.ndim == 2:
            out.update({column(key, j): v[:, j] for j in range(v.shape[1])})
        else:
            out[key] = v
    return out


def gather(record: dict, k: int) -> dict:
    """A flat record (columns ``via_0 ..``) with its via inputs as lists of ``k``."""
    out = {key: v for key, v in record.items()}
    for key in VIA_INPUTS:
        if column(key, 0) in record:
            out[key] = [float(record[column(key, j)]) for j in range(k)]
            for j in range(k):
                out.pop(column(key, j))
    return out
