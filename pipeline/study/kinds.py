"""What a study is: its kind, stated in the file (``kind = "..."``) or read from its tables.

The report's sections and the chunk solver's steps follow from the kind (not from column names).
"""

from __future__ import annotations

from .values import _BAD

__all__ = ["KINDS"]

KINDS = {
    "cases": "given cases (constants and zip groups of equal-length lists), solved and compared",
    "sweep": "a grid over one or more [inputs] axes (ranges or lists), solved and compared",
    "paper": "the article's figures (cases labelled fig1, fig2, ...) and its claims",
    "limits": "limits-first: the shortest t_s under [limits] per case",
    "design": "the shapes designed for the goals in [design]",
    "robot": "a multi-joint motion of a robot file, every joint designed",
}


def _kind(spec, axes) -> str:
    """The kind a study's tables make it (``kind`` not stated)."""
    if spec["robot"] is not None:
        return "robot"
    if spec["design"] is not None:
        return "design"
    if spec["limits_first"]:
        return "limits"
    return "sweep" if any(a.startswith("inputs.") for a, _ in axes) else "cases"


def _check_kind(spec, probs) -> None:
    """A stated kind must agree with the tables (``paper`` is a list of cases or a sweep)."""
    stated = spec.get("kind")
    if stated in (None, _BAD) or "robot" not in spec:
        return
    read = _kind(spec, [(f"inputs.{k}", 2) for k, p in spec["inputs"].items() if p[0] != "const"])
    allowed = {"paper": ("cases", "sweep"), "cases": ("cases", "sweep"), "sweep": ("cases", "sweep")}
    if read not in allowed.get(stated, (stated,)):
        need = {"robot": "robot = \"<name>\" and a [design] table", "design": "a [design] table",
                "limits": "a [limits] table"}
        why = (f"needs {need[stated]}" if stated in need else
               f"the study has a {'[design]' if read in ('design', 'robot') else '[limits]'} table")
        probs.append(("kind", f'kind = "{stated}" does not match the study: {why} '
                              f'(its tables make it "{read}")'))
