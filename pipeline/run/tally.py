"""The run's last line: what it ran, counted in the study's own terms.

``paper: 7 figures -> 14 rows: 7 closed-form, 7 fixed-point; 8 exact, 6 converged``, ``design-
article: 9 problems -> 658 rows: 9 designs, 640 front points, 9 references; 658 exact``,
``my-sweep: 6 cases (4 exact, 2 invalid)``: a row per case says only the cases and their statuses.
"""

from __future__ import annotations

from collections import Counter

from ..rundir import read_results

__all__ = ["counted", "run_line"]

#: What one input of a study is called, by kind (a robot study's input is a whole motion).
INPUT_WORDS = {"paper": "figure", "design": "problem", "robot": "motion"}
#: What a design run's rows are, by role, in the order they are listed.
ROLE_WORDS = {"design": ("design", "designs"), "front": ("front point", "front points"),
              "reference": ("reference", "references")}


def counted(n: int, word: str, plural: str | None = None) -> str:
    """``"1 case"``, ``"2 cases"``: the count and the word, singular or plural."""
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def _parts(study, out, n_rows: int) -> list[str]:
    """What the rows are: a design run's roles, a robot run's joints, the solvers that ran."""
    if study.kind == "robot":
        return [counted(n_rows, "joint")]
    if study.kind == "design":
        roles = Counter(read_results(out, ["role"])["role"].astype(str))
        return [counted(roles[r], *w) for r, w in ROLE_WORDS.items() if roles[r]]
    methods = study.solver["method"]
    if isinstance(methods, list | tuple) and len(methods) > 1:
        return [f"{n_rows // len(methods)} {m}" for m in methods]
    return []


def run_line(study, summary) -> str:
    """The run's last line (before the verdicts): inputs, rows and their statuses, the time,
    the run directory."""
    statuses = ", ".join(f"{n} {s}" for s, n in summary.counts.items())
    n_rows = sum(summary.counts.values())
    n_in = summary.n_cases if study.kind in ("design", "robot") else study.n_inputs
    inputs = counted(n_in, INPUT_WORDS.get(study.kind, "case"))
    parts = _parts(study, summary.out, n_rows)
    if n_rows == n_in and not parts:
        what = f"{inputs} ({statuses})"
    else:
        rows = "; ".join(p for p in (", ".join(parts), statuses) if p)
        what = f"{inputs} -> {counted(n_rows, 'row')}: {rows}"
    return f"{study.name}: {what} in {summary.seconds:.1f} s -> {summary.out}"
