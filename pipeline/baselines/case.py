"""What a baseline runs on: :class:`BaselineCase`, one solved case with the limits it is held to.

The limits are the study's own in limits-first mode (``v_max, a_max, j_max``), a design study's
hard goals (``design_v_max`` ...), else the homotopy trajectory's own peaks: the baselines are
then as fast as they can be under what the homotopy needs.  Everything here is in seconds, also
for a case with a ``time_unit``: the row's times are the given ones, and the batch evaluates the
model at ``t / time_unit`` and its metrics and path in seconds (docs/model.md, "15. Time scale").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..core.domain import WAYPOINTS
from ..core.paths import case_path
from ..core.solvers import BatchSolution

__all__ = ["BaselineCase", "baseline_cases", "NO_TRAJECTORY"]

#: Status of a per-case baseline on a case without limits or without a homotopy trajectory.
NO_TRAJECTORY = "skipped: no homotopy trajectory"


def _waypoint(name):
    return property(lambda self: float(self.row[name]), doc=f"The case's ``{name}`` (a float).")


@dataclass
class BaselineCase:
    """One case of a chunk as a baseline sees it.

    Attributes
    ----------
    row : dict
        The case's row (model inputs, ``samples``, study columns).
    v_max, a_max, j_max : float
        The limits (``j_max`` nan: none).
    limits_first : bool
        The study gives joint limits instead of a fixed duration (``row["t_s"]`` is then already
        the homotopy's shortest feasible one).
    batch, index : BatchSolution, int
        The homotopy's solution of the case's group and the case's place in it.
    homotopy : dict
        The homotopy's metrics of the case (``v_peak``, ``v_end``, ``continuity`` ...; empty
        where not given): the fixed-time baselines' ratios and end conditions.
    """

    row: dict
    v_max: float
    a_max: float
    j_max: float
    limits_first: bool
    batch: BatchSolution
    index: int
    homotopy: dict = field(default_factory=dict, repr=False)
    _path: tuple | None = field(default=None, repr=False)

    q0, via, final, t_v, t_s = (_waypoint(k) for k in WAYPOINTS)

    @property
    def has_via(self) -> bool:
        return bool(np.isfinite(self.via))

    @property
    def skip(self) -> str:
        """Why a per-case baseline does not run here ("" if it does)."""
        if not (np.isfinite(self.v_max) and np.isfinite(self.a_max)) \
                or self.batch.status[self.index] == "infeasible":
            return NO_TRAJECTORY
        return ""

    @property
    def path(self):
        """The homotopy's path ``s, q, dq/ds`` (:func:`pipeline.core.paths.case_path`), computed once."""
        if self._path is None:
            self._path = case_path(self.batch, self.index)
        return self._path


def _column(rows: pd.DataFrame, key: str) -> np.ndarray:
    if key not in rows:
        return np.full(len(rows), np.nan)
    return pd.to_numeric(rows[key], errors="coerce").to_numpy(float)


def _limits(rows: pd.DataFrame, key: str, limits_first: np.ndarray, own_peak) -> np.ndarray:
    """The study's limit in limits-first mode, a design study's (the hard goal), else the peak."""
    design = _column(rows, f"design_{key}")
    return np.where(limits_first, _column(rows, key),
                    np.where(np.isfinite(design), design, np.asarray(own_peak, float)))


def baseline_cases(rows: pd.DataFrame, b: BatchSolution, peaks: dict,
                   limits_first: np.ndarray) -> list[BaselineCase]:
    """The cases of a solved group: ``rows`` (one per case of ``b``), the homotopy's metrics
    ``peaks`` (``v_peak, a_peak, j_peak``, and any others: each case's :attr:`homotopy`) and the
    limits-first mask."""
    lim = np.asarray(limits_first, bool)
    v, a, j = (_limits(rows, k, lim, peaks[f"{k[0]}_peak"]) for k in ("v_max", "a_max", "j_max"))
    return [BaselineCase(r, float(v[i]), float(a[i]), float(j[i]), bool(lim[i]), b, i,
                         {k: x[i] for k, x in peaks.items()})
            for i, r in enumerate(rows.to_dict("records"))]
