"""Case ids: the canonical JSON of a case's resolved values and its SHA-256.

The inputs' JSON and the other values' JSON are built apart (a study's grid is the product of
its input combinations and its solver/limits/design combinations) and hashed together.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from ..core.domain import INPUTS, VIA_INPUTS
from .schema import DESIGN_COLUMNS, DESIGN_DEFAULTS, DESIGN_LATER, LIMIT_KEYS, TIME_UNIT
from .vias import component, via_count

__all__ = ["case_id"]


def _canon(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _f(v):
    v = float(v)
    return None if math.isnan(v) else v + 0.0  # -0.0 -> 0.0


def _inputs_json(row) -> str:
    k = via_count(row)
    if k:  # k via points: the via inputs as lists of k
        text = _canon({key: ([_f(row[component(key, j)]) for j in range(k)] if key in VIA_INPUTS
                             else _f(row[key])) for key in INPUTS})
    else:
        text = _canon({k: _f(row[k]) for k in INPUTS})
    unit = row.get(TIME_UNIT, 1.0)
    return text if unit == 1.0 else text[:-1] + _unit_json(unit) + "}"


def _unit_json(unit) -> str:
    """The time unit's part of the inputs' JSON: only where it is not 1, so that the ids of the
    studies before it (every time in seconds) stay what they were."""
    return f',"{TIME_UNIT}":' + _canon(_f(unit))


def _others_json(row) -> str:
    design = ""
    if row.get("design_continuity", "") not in ("", None):  # design studies only
        design = ',"design":' + _canon({k: (_f(row[c]) if isinstance(row[c], float | np.floating)
                                           else row[c].item() if hasattr(row[c], "item")
                                           else row[c]) for k, c in
                                       zip(DESIGN_DEFAULTS, DESIGN_COLUMNS, strict=True)
                                       if k not in DESIGN_LATER})
        for k in DESIGN_LATER:  # newer keys: only where they differ from their default
            v = row.get(f"design_{k}", DESIGN_DEFAULTS[k])
            if v != DESIGN_DEFAULTS[k]:
                design += f',"design_{k}":' + _canon(_plain(v))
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
    """``_canon({key: column[i]})`` for every row ``i`` of equal-length columns (a list of
    columns: a JSON list per row): one format string per row, each distinct value of a column
    formatted once (:func:`_texts`)."""
    fields, parts = [], []
    for k in sorted(columns):
        col = columns[k]
        cols = col if isinstance(col, list) else [col]
        slots = ",".join(["%s"] * len(cols))
        fields.append(json.dumps(k) + ":" + (f"[{slots}]" if isinstance(col, list) else slots))
        parts += [_texts(c).tolist() for c in cols]
    fmt = "{" + ",".join(fields) + "}"
    return np.array([fmt % row for row in zip(*parts, strict=True)], dtype=object)


def _inputs_jsons(columns: dict) -> np.ndarray:
    """:func:`_inputs_json` of every row of the input columns (the same text)."""
    k = via_count(columns)
    text = _json_rows({key: [columns[component(key, j)] for j in range(k)] if k and key in VIA_INPUTS
                       else columns[key] for key in INPUTS})
    unit = columns.get(TIME_UNIT)
    if unit is None or (unit == 1.0).all():
        return text
    other = np.flatnonzero(unit != 1.0)
    text = np.array(text, dtype=object)
    text[other] = [t[:-1] + _unit_json(u) + "}" for t, u in
                   zip(text[other].tolist(), unit[other].tolist(), strict=True)]
    return text


def _others_jsons(columns: dict) -> np.ndarray:
    """:func:`_others_json` of every row of the other columns (the same text)."""
    text = ""
    if "design_continuity" in columns:  # design studies only
        text = ',"design":' + _json_rows({k: columns[c] for k, c in
                                          zip(DESIGN_DEFAULTS, DESIGN_COLUMNS, strict=True)
                                          if k not in DESIGN_LATER})
        for k in DESIGN_LATER:  # as in _others_json: only where they differ from their default
            col = np.asarray(columns.get(f"design_{k}", np.full(len(text), DESIGN_DEFAULTS[k])),
                             dtype=object)
            extra = np.where(col == DESIGN_DEFAULTS[k], "", f',"design_{k}":' + _texts(col))
            text = text + extra
        if "robot" in columns:
            text = text + ',"robot":' + _json_rows({k: columns[k] for k in ("robot", "joints")})
    return (text + ',"limits":' + _json_rows({k: columns[k] for k in LIMIT_KEYS})
            + ',"samples":' + _texts(columns["samples"])
            + ',"solver":' + _json_rows({k: columns[k] for k in ("max_iter", "method", "s_v0",
                                                                  "tol")}) + "}")


def _hash(inputs_json: str, others_json: str) -> str:
    return _hashes([inputs_json], [others_json])[0]


def _hashes(inputs_jsons, others_jsons) -> list[str]:
    """:func:`case_id` of every row from its two JSON parts: the first 8 bytes of the SHA-256,
    in hex."""
    sha = hashlib.sha256
    return [sha(('{"inputs":' + a + b).encode()).digest()[:8].hex()
            for a, b in zip(inputs_jsons, others_jsons, strict=True)]


def case_id(row) -> str:
    """Stable id of one case: the first 16 hex digits of the SHA-256 of its canonical JSON.

    The JSON (sorted keys, no spaces, NaN as null, -0.0 as 0.0, floats by shortest repr) is
    ``{"inputs": {q0, via, final, t_v, t_s, n, a, n_v, a_v}, "limits": {a_max, j_max, v_max},
    "samples": int, "solver": {max_iter, method, s_v0, tol}}`` with the resolved values (the
    inputs end with ``"time_unit"`` where it is not 1); labels,
    rule names and the study do not enter it.  With ``k`` via points (columns ``via_0`` ...,
    :mod:`.vias`) ``via, t_v, n_v, a_v`` are lists of ``k``.

    Parameters
    ----------
    row : mapping
        A row of :meth:`Study.cases` (or any mapping with those columns).
    """
    return _hash(_inputs_json(row), _others_json(row))
