"""``[report]``: what the report shows besides what it picks itself.

``cases`` names cases whose profiles the report draws next to its representative ones (best,
median and worst t_s / T*): each entry is a label, a case id or a series name of the study.
The structure is checked with the rest of the file; the entries against the expanded study.
"""

from __future__ import annotations

import numpy as np

from .messages import _did_you_mean, _q, _table, _tname
from .schema import REPORT_KEYS

__all__ = ["MAX_REPORT_CASES"]

#: Entries of ``[report] cases`` at most (each is a figure of the report).
MAX_REPORT_CASES = 50


def _report_table(top, probs) -> dict:
    """``[report]`` with its defaults; ``cases`` a list of strings."""
    t = _table(top.get("report", {}), "report", REPORT_KEYS, probs) or {}
    cases = t.get("cases", [])
    if not isinstance(cases, list):
        probs.append(("report.cases", f"expected a list of labels or case ids, got {_tname(cases)}"))
        return {"cases": []}
    if len(cases) > MAX_REPORT_CASES:
        probs.append(("report.cases", f"{len(cases)} entries: at most {MAX_REPORT_CASES} (each "
                                      "is a figure)"))
    for i, x in enumerate(cases):
        if not isinstance(x, str) or not x:
            probs.append((f"report.cases[{i}]", f"expected a label or a case id, got {_tname(x)}"))
    return {"cases": [x for x in cases if isinstance(x, str)]}


def _check_report_cases(study, probs) -> None:
    """Every ``[report] cases`` entry names a case of the study (a label, a case id or a
    series name); the case table is expanded only when an entry is not a label."""
    entries = study.report["cases"]
    if not entries:
        return
    labels = set(np.asarray(study._inputs["label"][1], dtype=object).tolist()) - {""}
    rest = [(i, x) for i, x in enumerate(entries) if x not in labels]
    if not rest:
        return
    cases = study.cases()
    known = set(cases["case_id"]) | set(cases["series"])
    for i, x in rest:
        if x in known:
            continue
        hint = _did_you_mean(x, sorted(labels), nocase=True) if labels else ""
        named = (f"labels: {', '.join(sorted(labels)[:8])}" + (", ..." if len(labels) > 8 else "")
                 if labels else "the study has no labels")
        probs.append((f"report.cases[{i}]", f"{_q(x)} is not a label, case id or series name of "
                                            f"this study{hint} ({named}; case ids and series "
                                            "names: `python -m pipeline run STUDY --dry-run`)"))
