"""The wording of study problems: quoting, type names, key paths, "did you mean".

A problem is a ``(key path, message)`` pair, collected in a list ``probs`` and shown as
``<file name>: <key.path>: <message>``.
"""

from __future__ import annotations

import difflib
import json
import re

_SAFE = re.compile(r"[A-Za-z0-9_-]+")


def _q(s) -> str:
    """``s`` quoted as JSON, cut to 40 characters."""
    s = str(s)
    return json.dumps(s if len(s) <= 40 else s[:40] + "...")


def _tname(x) -> str:
    """What a TOML value is, for "expected ..., got ..."."""
    if isinstance(x, bool):
        return f"a boolean ({str(x).lower()})"
    if isinstance(x, int | float):
        return f"a number ({x!r})"
    if isinstance(x, str):
        return f"a string ({_q(x)})"
    return {list: "an array", dict: "a table"}.get(type(x), f"a {type(x).__name__}")


def _show(v) -> str:
    return '"none"' if v is None else _q(v) if isinstance(v, str) else f"{v:g}"


def _either(options) -> str:
    options = list(options)
    return options[0] if len(options) == 1 else ", ".join(options[:-1]) + " or " + options[-1]


def _did_you_mean(x: str, options, nocase=False) -> str:
    """`` (did you mean "..."?)`` for the closest of ``options`` (a case-insensitive match
    first if ``nocase``), or ""."""
    close = ([v for v in options if v.lower() == x.lower()] if nocase else []) \
        or difflib.get_close_matches(x, options, n=1)
    return f" (did you mean {_q(close[0])}?)" if close else ""


def _join(parent: str, key) -> str:
    """The key path ``parent.key`` (characters other than letters, digits, _ and - as _)."""
    key = str(key)
    safe = key if _SAFE.fullmatch(key) else re.sub(r"[^A-Za-z0-9_-]", "_", key) or "_"
    return f"{parent}.{safe}" if parent else safe


def _unknown(key, allowed) -> str:
    key = str(key)
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"did you mean {_q(close[0])}?" if close else "allowed: " + ", ".join(allowed)
    shown = "" if _SAFE.fullmatch(key) else f" {_q(key)}"
    return f"unknown key{shown} ({hint})"


def _table(x, path, allowed, probs) -> dict | None:
    """The known keys of table ``x``; unknown keys and a non-table are reported."""
    if not isinstance(x, dict):
        probs.append((path, f"expected a table, got {_tname(x)}"))
        return None
    for k in x:
        if k not in allowed:
            probs.append((_join(path, k), _unknown(k, allowed)))
    return {k: v for k, v in x.items() if k in allowed}
