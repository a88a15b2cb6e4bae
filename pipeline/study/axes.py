"""Axes: parsed values (constants, lists, ranges) as the axes of the study's grid.

An axis is ``(name, {column: parsed})``: one ``[inputs]`` key, a zip group (several columns
that advance together) or one ``[solver]``/``[limits]``/``[design]`` key.  The grid is their
product in order, the first axis varying slowest.
"""

from __future__ import annotations

import numpy as np


def _length(parsed) -> int:
    kind, v = parsed
    return 1 if kind == "const" else v[2] if kind == "range" else len(v)


def _lengths(axes) -> list[tuple[str, int]]:
    """``(name, length)`` per axis."""
    return [(a, _length(next(iter(cols.values())))) for a, cols in axes]


def _materialize(parsed) -> list:
    kind, v = parsed
    if kind != "range":
        return v
    start, stop, num, log = v
    with np.errstate(all="ignore"):
        return (np.geomspace if log else np.linspace)(start, stop, num).tolist()


def _split(entries: dict, axis_name) -> tuple[dict, list]:
    """Constants and ``(axis name, {column: parsed})`` axes, in order, from parsed entries."""
    const, axes = {}, []
    for key, parsed in entries.items():
        if parsed[0] == "const":
            const[key] = parsed[1]
        else:
            axes.append((axis_name(key), {key: parsed}))
    return const, axes


def _rows(axes) -> list:
    """Per axis, the list of its rows as dicts (ranges materialized)."""
    out = []
    for _, cols in axes:
        mat = {k: _materialize(p) for k, p in cols.items()}
        out.append([dict(zip(mat, r, strict=True)) for r in zip(*mat.values(), strict=True)])
    return out


def _repeated(pairs, axes, case_number, n_other, size, probs) -> None:
    """Report repeated cases (same case_id), naming the first axis where two of them differ."""
    i, j = pairs[0]
    shape = [n for _, n in axes]
    a, b = np.unravel_index(i, shape), np.unravel_index(j, shape)
    axis = next(name for (name, _), x, y in zip(axes, a, b, strict=True) if x != y)
    n = len(pairs) * n_other
    probs.append((axis, f"case {case_number(j)} repeats case {case_number(i)}: the same inputs "
                        f"give the same case_id ({n} repeated case{'s' * (n != 1)} of {size})"))
