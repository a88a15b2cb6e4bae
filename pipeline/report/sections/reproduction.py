"""The article's claims recomputed from the model (paper runs)."""

from __future__ import annotations

from ...paper import reproduction_table
from ..blocks import Section, Table, Text, cells
from ..run import Run


def section(run: Run) -> Section:
    rt = reproduction_table()
    ok = rt["reproduced"].eq("reproduced")
    text = Text(f"Each claim of the article recomputed from the model "
                f"(`pipeline.paper.reproduction_table()`, `python -m pipeline paper`): "
                f"**{int(ok.sum())} of {len(rt)} reproduced** at the printed precision; "
                "the reason column says why the others are not.")
    table = Table(cells(rt, 6), "Reproduction of the article's claims",
                  ["ok" if v else "bad" for v in ok])
    return Section("Reproduction of the article", "reproduction", [text, table])
