"""Case ids: the canonical JSON of a case's resolved values and its SHA-256.

The inputs' JSON and the other values' JSON are built apart (a study's grid is the product of
its input combinations and its solver/limits/design combinations) and hashed together.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from ..domain import INPUTS
from .schema import DESIGN_COLUMNS, DESIGN_DEFAULTS, LIMIT_KEYS

__all__ = ["case_id"]


def _canon(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _f(v):
    v = float(v)
    return None if math.isnan(v) else v + 0.0  # -0.0 -> 0.0


def _inputs_json(row) -> str:
    return _canon({k: _f(row[k]) for k in INPUTS})


def _others_json(row) -> str:
    design = ""
    if row.get("design_continuity", "") not in ("", None):  # design studies only
        design = ',"design":' + _canon({k: (_f(row[c]) if isinstance(row[c], float | np.floating)
                                           else row[c].item() if hasattr(row[c], "item")
                                           else row[c]) for k, c in
                                       zip(DESIGN_DEFAULTS, DESIGN_COLUMNS, strict=True)})
        if row.get("robot", ""):
            design += ',"robot":' + _canon({"robot": row["robot"], "joints": row["joints"]})
    return (design + ',"limits":' + _canon({k: _f(row[k]) for k in LIMIT_KEYS})
            + ',"samples":' + _canon(int(row["samples"]))
            + ',"solver":' + _canon({"max_iter": int(row["max_iter"]), "method": str(row["method"]),
                                    "s_v0": _f(row["s_v0"]), "tol": _f(row["tol"])}) + "}")


def _plain(v):
    """A column's value as :func:`_canon` takes it (floats through :func:`_f`)."""
    if isinstance(v, float | np.floating):
        return _f(v)
    return v.item() if isinstance(v, np.generic) else v


def _texts(column) -> np.ndarray:
    """``_canon`` of every value of a column (an object array), each distinct value once."""
    values, inverse = np.unique(np.asarray(column), return_inverse=True)
    return np.array([_canon(_plain(v)) for v in values], dtype=object)[inverse.reshape(-1)]


def _json_rows(columns: dict) -> np.ndarray:
    """``_canon({key: column[i]})`` for every row ``i`` of equal-length columns."""
    out = None
    for n, k in enumerate(sorted(columns)):
        text = ("{" if n == 0 else ",") + json.dumps(k) + ":" + _texts(columns[k])
        out = text if out is None else out + text
    return out + "}"


def _inputs_jsons(columns: dict) -> np.ndarray:
    """:func:`_inputs_json` of every row of the input columns (the same text)."""
    return _json_rows({k: columns[k] for k in INPUTS})


def _others_jsons(columns: dict) -> np.ndarray:
    """:func:`_others_json` of every row of the other columns (the same text)."""
    text = ""
    if "design_continuity" in columns:  # design studies only
        text = ',"design":' + _json_rows({k: columns[c] for k, c in
                                          zip(DESIGN_DEFAULTS, DESIGN_COLUMNS, strict=True)})
        if "robot" in columns:
            text = text + ',"robot":' + _json_rows({k: columns[k] for k in ("robot", "joints")})
    return (text + ',"limits":' + _json_rows({k: columns[k] for k in LIMIT_KEYS})
            + ',"samples":' + _texts(columns["samples"])
            + ',"solver":' + _json_rows({k: columns[k] for k in ("max_iter", "method", "s_v0",
                                                                  "tol")}) + "}")


def _hash(inputs_json: str, others_json: str) -> str:
    return hashlib.sha256(('{"inputs":' + inputs_json + others_json).encode()).hexdigest()[:16]


def case_id(row) -> str:
    """Stable id of one case: the first 16 hex digits of the SHA-256 of its canonical JSON.

    The JSON (sorted keys, no spaces, NaN as null, -0.0 as 0.0, floats by shortest repr) is
    ``{"inputs": {q0, via, final, t_v, t_s, n, a, n_v, a_v}, "limits": {a_max, j_max, v_max},
    "samples": int, "solver": {max_iter, method, s_v0, tol}}`` with the resolved values; labels,
    rule names and the study do not enter it.

    Parameters
    ----------
    row : mapping
        A row of :meth:`Study.cases` (or any mapping with those columns).
    """
    return _hash(_inputs_json(row), _others_json(row))
