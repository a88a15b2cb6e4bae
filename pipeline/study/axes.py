"""Axes: parsed values (constants, lists, ranges) as the axes of the study's grid.

An axis is ``(name, {column: parsed})``: one ``[inputs]`` key, a zip group (several columns
that advance together) or one ``[solver]``/``[limits]``/``[design]`` key.  The grid is their
product in order, the first axis varying slowest.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd


def _length(parsed) -> int:
    kind, v = parsed
    return 1 if kind == "const" else v[2] if kind == "range" else len(v)


def _lengths(axes) -> list[tuple[str, int]]:
    """``(name, length)`` per axis."""
    return [(a, _length(next(iter(cols.values())))) for a, cols in axes]


def _materialize(parsed):
    """An axis's values: the list given, or a float array for a range."""
    kind, v = parsed
    if kind != "range":
        return v
    start, stop, num, log = v
    return _geomspace(start, stop, num) if log else np.linspace(start, stop, num)


def _geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``np.geomspace`` (``10**linspace(log10 start, log10 stop)``, the ends exact) by the C
    library's ``log10`` and ``pow``, one value at a time: numpy's own calls SIMD versions on
    AVX-512 machines, which differ from these in the last bit at some points, and the values
    enter the case ids, which must not depend on the machine."""
    exps = np.linspace(math.log10(start), math.log10(stop), num).tolist()
    out = np.array([math.pow(10.0, e) for e in exps], dtype=float)
    if num:
        out[0] = start
    if num > 1:
        out[-1] = stop
    return out


def _held(axes) -> dict:
    """``column -> (axis number, values)`` of every column an axis holds (ranges as arrays)."""
    return {k: (j, _materialize(p)) for j, (_, cols) in enumerate(axes)
            for k, p in cols.items()}


def _broadcast(values, j, shape) -> np.ndarray:
    """The values of axis ``j`` (one per row) for every point of the grid ``shape``, flat, the
    first axis varying slowest."""
    values = np.asarray(values)
    view = values.reshape([1] * j + [-1] + [1] * (len(shape) - j - 1))
    return np.broadcast_to(view, shape).flatten()


def _first_repeat(columns: list) -> tuple:
    """Repeated rows of equal-length columns (NaN equals NaN, -0.0 equals 0.0):
    ``(count, (i, j))``, ``j`` the first row equal to an earlier one and ``i`` that earlier row,
    or ``(0, None)``.  Rows are hashed column by column; rows of equal hash are compared."""
    n = len(columns[0]) if columns else 0
    if n < 2 or not columns:
        return 0, None
    hashes = np.zeros(n, np.uint64)
    for col in columns:
        if col.dtype.kind == "f":
            col = col + 0.0
            if np.isnan(col).any():
                col[np.isnan(col)] = np.nan  # one NaN
        hashes = hashes * np.uint64(0x100000001B3) ^ pd.util.hash_array(col)
    suspects = np.flatnonzero(pd.Series(hashes).duplicated(keep=False).to_numpy())
    if not suspects.size:
        return 0, None
    frame = pd.DataFrame({c: col[suspects] + 0.0 if col.dtype.kind == "f" else col[suspects]
                          for c, col in enumerate(columns)})
    group = frame.groupby(list(frame.columns), dropna=False, sort=False).ngroup().to_numpy()
    _, first = np.unique(group, return_index=True)
    repeat = np.ones(len(suspects), bool)
    repeat[first] = False
    if not repeat.any():
        return 0, None
    k = int(np.argmax(repeat))
    return int(repeat.sum()), (int(suspects[first[group[k]]]), int(suspects[k]))


def _split(entries: dict, axis_name) -> tuple[dict, list]:
    """Constants and ``(axis name, {column: parsed})`` axes, in order, from parsed entries."""
    const, axes = {}, []
    for key, parsed in entries.items():
        if parsed[0] == "const":
            const[key] = parsed[1]
        else:
            axes.append((axis_name(key), {key: parsed}))
    return const, axes


def _repeated(count, pair, axes, case_number, n_other, size, probs) -> None:
    """Report ``count`` repeated cases (same case_id), naming the first axis where the first
    pair ``(i, j)`` differs."""
    i, j = pair
    shape = [n for _, n in axes]
    a, b = np.unravel_index(i, shape), np.unravel_index(j, shape)
    axis = next(name for (name, _), x, y in zip(axes, a, b, strict=True) if x != y)
    n = count * n_other
    probs.append((axis, f"case {case_number(j)} repeats case {case_number(i)}: the same inputs "
                        f"give the same case_id ({n} repeated case{'s' * (n != 1)} of {size})"))
