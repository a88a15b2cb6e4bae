"""The waypoints a baseline passes on a case, for any number of via points.

A case of one via point carries it in its row (``via, t_v``); a case of ``k`` via points
(docs/model.md, "13. Several via points") carries NaN there and its via points in the solved
batch's ``(N, k)`` inputs. :func:`via_arrays` reads both the same way, so a baseline is written
once for every ``k``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core.domain import via_columns
from .case import BaselineCase

__all__ = ["via_arrays", "waypoints", "single_via"]


def via_arrays(cases: Sequence[BaselineCase]) -> tuple[np.ndarray, np.ndarray]:
    """``(via, t_v)`` of the cases, each ``(N, k)`` (a row of NaN: point to point); ``k = 1``
    for cases of one via point."""
    rows = [via_columns(c.batch.inputs) for c in cases]
    via = np.stack([w["via"][c.index] for w, c in zip(rows, cases, strict=True)]).astype(float)
    t_v = np.stack([w["t_v"][c.index] for w, c in zip(rows, cases, strict=True)]).astype(float)
    return via, t_v


def waypoints(case: BaselineCase) -> tuple[np.ndarray, np.ndarray]:
    """Times ``0, t_1, .., t_k, t_s`` and positions ``q0, theta_1, .., theta_k, S_f`` of one
    case (``k = 0``: point to point)."""
    via, t_v = (x[0] for x in via_arrays([case]))
    keep = ~np.isnan(via)
    return (np.concatenate([[0.0], t_v[keep], [case.t_s]]),
            np.concatenate([[case.q0], via[keep], [case.final]]))


def single_via(case: BaselineCase) -> float:
    """The via position of a case of one via point (given as a scalar or a list of one), else
    nan: a motion's ``via_time`` is defined for one via point only."""
    _, pos = waypoints(case)
    return float(pos[1]) if pos.size == 3 else np.nan
