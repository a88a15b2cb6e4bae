"""Study names: what ``name`` may be, since it names ``data/<name>/`` and ``reports/<name>/``.

A name is one path component: no separators, no ``..``, no leading dot or dash, short enough
for every file system (the directories it names hold files of their own).
"""

from __future__ import annotations

import re

from .messages import _q, _tname

__all__ = ["NAME_PATTERN", "MAX_NAME", "name_problem"]

#: What a name may hold.
NAME_PATTERN = "[a-z0-9][a-z0-9._-]*"
#: Longest name, in characters.
MAX_NAME = 100
_NAME = re.compile(NAME_PATTERN)


def name_problem(name) -> str | None:
    """What is wrong with ``name`` as a study name (one line), or None."""
    if not (isinstance(name, str) and _NAME.fullmatch(name)):
        shown = _q(name) if isinstance(name, str) else _tname(name)
        return f"{shown} is not a valid name: use {NAME_PATTERN}"
    if len(name) > MAX_NAME:
        return f"{_q(name)} is too long ({len(name)} characters): at most {MAX_NAME}"
    return None
