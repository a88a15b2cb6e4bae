"""Parsing one study value: scalars (numbers, named strings, integers), lists and ranges.

Every parser reports what is wrong to ``probs`` and returns :data:`_BAD` (or None for an axis)
instead of raising, so that validation collects every problem at once.
"""

from __future__ import annotations

import math

from .messages import _did_you_mean, _either, _join, _q, _tname, _unknown
from .schema import RANGE_KEYS

_BAD = object()  # an invalid value, already reported


def _num(x) -> float | None:
    """``float(x)`` for an int or a float (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    try:
        return float(x)
    except OverflowError:
        return math.inf if x > 0 else -math.inf


def _scalar(x, path, probs, strings=(), number=True):
    """A float (if ``number``) or one of ``strings`` (``"none"`` gives None); else ``_BAD``."""
    v = _num(x) if number else None
    if v is not None:
        return v
    if isinstance(x, str) and x in strings:
        return None if x == "none" else x
    expected = _either((["a number"] if number else []) + [_q(s) for s in strings])
    if isinstance(x, str) and strings:
        probs.append((path, f"unknown value {_q(x)}{_did_you_mean(x, strings, nocase=True)}: "
                            f"expected {expected}"))
    else:
        probs.append((path, f"expected {expected}, got {_tname(x)}"))
    return _BAD


def _positive(x, path, probs):
    v = _scalar(x, path, probs)
    if v is not _BAD and not (math.isfinite(v) and v > 0):
        probs.append((path, f"must be a finite number > 0 (got {v:g})"))
        return _BAD
    return v


def _integer(x, path, probs, minimum, maximum):
    """An integer in ``[minimum, maximum]`` (the maximum keeps it an int64 and the work sane)."""
    if isinstance(x, bool) or not isinstance(x, int):
        probs.append((path, f"expected an integer >= {minimum}, got {_tname(x)}"))
        return _BAD
    if x < minimum:
        probs.append((path, f"must be at least {minimum} (got {x})"))
        return _BAD
    if x > maximum:
        probs.append((path, f"must be at most {maximum:_} (got {x:_})"))
        return _BAD
    return x


def _s_v0(x, path, probs):
    v = _scalar(x, path, probs, ("via",))
    if v == "via":
        return math.nan
    if v is not _BAD and not math.isfinite(v):
        probs.append((path, f"must be a finite number or \"via\" (got {v:g})"))
        return _BAD
    return v


def _label(x, path, probs):
    if isinstance(x, str):
        return x
    probs.append((path, f"expected a string, got {_tname(x)}"))
    return _BAD


def _range(t, path, probs):
    """Check a ``{start, stop, num, log}`` table: ``("range", (start, stop, num, log))``."""
    n0 = len(probs)
    for k in t:
        if k not in RANGE_KEYS:
            probs.append((_join(path, k), _unknown(k, RANGE_KEYS)))
    for k in ("start", "stop", "num"):
        if k not in t:
            probs.append((f"{path}.{k}", "missing: a range table needs start, stop and num"))
    bounds = {}
    for k in ("start", "stop"):
        if k in t:
            v = _num(t[k])
            if v is None or not math.isfinite(v):
                probs.append((f"{path}.{k}", f"expected a finite number, got {_tname(t[k])}"))
            else:
                bounds[k] = v
    num = t.get("num", 1)
    if isinstance(num, bool) or not isinstance(num, int):
        probs.append((f"{path}.num", f"expected an integer >= 1, got {_tname(num)}"))
    elif num < 1:
        probs.append((f"{path}.num", f"num = {num}: an axis needs at least one value"))
    log = t.get("log", False)
    if not isinstance(log, bool):
        probs.append((f"{path}.log", f"expected true or false, got {_tname(log)}"))
    elif log and any(v <= 0 for v in bounds.values()):
        shown = ", ".join(f"{k} = {v:g}" for k, v in bounds.items())
        probs.append((f"{path}.log", f"log = true needs start and stop > 0 (got {shown})"))
    if len(probs) > n0:
        return None
    return "range", (bounds["start"], bounds["stop"], num, log)


def _values(x, path, parse, probs, ranges=True, scalar=True):
    """``("const", v)``, ``("axis", [v, ...])``, ``("range", spec)``, or None if invalid."""
    if isinstance(x, dict) and ranges:
        return _range(x, path, probs)
    if isinstance(x, list):
        if not x:
            probs.append((path, "empty list: an axis needs at least one value"))
            return None
        vals = [parse(v, f"{path}[{i}]") for i, v in enumerate(x)]
        return None if any(v is _BAD for v in vals) else ("axis", vals)
    if not scalar:
        probs.append((path, f"expected a list (a zip group holds lists), got {_tname(x)}"))
        return None
    v = parse(x, path)
    return None if v is _BAD else ("const", v)
