"""The validated, expanded study: its settings and the table of its cases.

Cases are the product of the input combinations and the other (solver, limits, design)
combinations; both tables are kept apart and joined by :meth:`Study.cases`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .ids import _hashes, _inputs_jsons, _others_jsons
from .schema import COLUMNS, DESIGN_COLUMNS, INVALID
from .series import SeriesPlan, series_names
from .vias import components, via_count

__all__ = ["Study"]


@dataclass(frozen=True)
class Study:
    """A validated study.  Build with :func:`load_study` or :func:`parse_study`.

    Attributes
    ----------
    name, description : str
    kind : str
        One of :data:`KINDS`: stated by the file's ``kind`` key or read from its tables.
    source_text : str
        The file's text ("" when parsed from a dict).
    source_path : Path or None
    axes : list of (str, int)
        Axis names (``inputs.n``, ``zip.figure``, ``solver.method``, ``limits.v_max``) and
        lengths, in expansion order (first varies slowest).
    solver : dict
        ``method``, ``tol``, ``max_iter``, ``s_v0`` as given (lists for axes), defaults filled.
    samples : int
    baselines : dict of str to bool
    limits_first : bool
    limits : dict
        ``v_max``, ``a_max``, ``j_max`` as given (empty unless limits-first).
    design : dict or None
        The ``[design]`` table as given (None: not a design study).
    robot : dict or None
        ``{"robot": name or file, "joints": JSON of the per-joint waypoints}`` (robot studies).
    report : dict
        The ``[report]`` table: ``cases``, the labels or case ids whose profiles the report
        draws besides the ones it picks (empty list: none).
    invalid : str
        ``[grid] invalid`` (or its override): ``"refuse"`` or ``"skip"``.  A skipping study
        with cases outside the domain has the column :data:`~.schema.INVALID` (their message,
        "" for the others; :attr:`n_invalid` counts them).
    """

    name: str
    description: str
    source_text: str
    source_path: Path | None
    axes: list
    kind: str
    solver: dict
    samples: int
    baselines: dict
    limits_first: bool
    limits: dict = field(default_factory=dict)
    design: dict | None = None
    robot: dict | None = None
    report: dict = field(default_factory=lambda: {"cases": []})
    invalid: str = "refuse"
    _series: SeriesPlan = field(default_factory=SeriesPlan, repr=False, compare=False)
    _inputs: dict = field(default_factory=dict, repr=False, compare=False)
    _others: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def size(self) -> int:
        """Number of cases (the product of the axis lengths)."""
        return math.prod(n for _, n in self.axes)

    @property
    def n_inputs(self) -> int:
        """Number of distinct inputs (the cases before the solver, limits and design values
        vary them: a figure run with two solvers is one input, two cases)."""
        return self.size // len(self._others["method"])

    @property
    def columns(self) -> tuple:
        """Columns of :meth:`cases`: :data:`COLUMNS`, the via points' (``via_0`` ..., a study with
        ``[via_points]``), then :data:`DESIGN_COLUMNS` in a design
        study, then ``robot, joints`` in a robot study."""
        return (COLUMNS + tuple(components(via_count(self._inputs)))
                + (DESIGN_COLUMNS if self.design is not None else ())
                + (("robot", "joints") if self.robot is not None else ())
                + ((INVALID,) if INVALID in self._inputs else ()))

    @property
    def n_invalid(self) -> int:
        """Cases outside the domain that a skipping study keeps as ``invalid`` rows."""
        if INVALID not in self._inputs:
            return 0
        codes, values = self._inputs[INVALID]
        per_input = int((values[codes] != "").sum())
        return per_input * (self.size // len(codes))

    def _frame(self, index: np.ndarray) -> pd.DataFrame:
        m = len(self._others["method"])
        i_in, i_ot = index // m, index % m
        ids = _hashes(_jsons(_inputs_jsons, self._inputs, i_in),
                      _jsons(_others_jsons, self._others, i_ot))
        cols = {"case_id": ids}
        for c in self.columns[1:]:
            if c == "series":
                continue
            src, idx = (self._inputs, i_in) if c in self._inputs else (self._others, i_ot)
            col = src[c]
            cols[c] = col[1][col[0][idx]] if isinstance(col, tuple) else col[idx]  # (codes, values)
        frame = pd.DataFrame(cols, columns=list(self.columns))
        frame["series"] = series_names(self._series, frame)
        return frame

    def cases(self) -> pd.DataFrame:
        """One row per case, in expansion order; the columns are :attr:`columns`."""
        return self._frame(np.arange(self.size))

    def describe(self, k: int = 5) -> str:
        """Summary for ``--dry-run``: size, axes with lengths and the first ``k`` cases."""
        axes = " x ".join(f"{a} ({n})" for a, n in self.axes) or "no axes"
        head = self._frame(np.arange(min(k, self.size)))
        keep = ["case_id"] + [c for c in self.columns[1:] if c not in ("tol", "max_iter", "samples",
                                                                      "joints", INVALID)
                              and (head[c].astype(str).ne("").any() if head[c].dtype != float
                                   else head[c].notna().any())]
        table = head[keep].rename(index=lambda i: i + 1).rename_axis("case").to_string()
        skipped = (f" ({self.n_invalid} outside the domain: kept as invalid rows, not solved)"
                   if self.n_invalid else "")
        lines = [f"study {self.name}" + (f": {self.description}" if self.description else ""),
                 f"{self.size} case{'s' * (self.size != 1)} = {axes}{skipped}",
                 f"solver: tol {self.solver['tol']}, max_iter {self.solver['max_iter']}; "
                 f"samples {self.samples}; baselines: "
                 + (", ".join(b for b, on in self.baselines.items() if on) or "none"),
                 *(["design: " + ", ".join(f"{k} {v}" for k, v in self.design.items())
                    + (f"; robot {self.robot['robot']}" if self.robot else "")]
                   if self.design is not None else []),
                 f"first {len(head)} case{'s' * (len(head) != 1)}:", table]
        return "\n".join(lines)


def _jsons(texts, columns: dict, index: np.ndarray) -> list:
    """The JSON of the rows ``index`` of a table (each distinct row formatted once)."""
    rows, inverse = np.unique(index, return_inverse=True)
    return texts({c: v[rows] for c, v in columns.items()
                  if not isinstance(v, tuple)})[inverse.reshape(-1)].tolist()
