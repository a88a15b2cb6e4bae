"""A case solved by several solvers (the closed form and the iteration: one trajectory) counted
once: one row, the closed form's, and a column naming every solver that ran it and how it ended.

The report's tables and counts and the run's verdicts count cases this way ("7 figures", not 14
rows of the paper study's two solvers).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core.domain import INPUTS
from .vias import components, via_count

__all__ = ["SOLVERS", "KEY_COLUMNS", "one_per_case"]

#: The column that says which solvers ran a case, where a run solves each case with several.
SOLVERS = "solvers"
#: The columns that tell two cases apart besides the solver's (with the via points' columns).
KEY_COLUMNS = ("label", *INPUTS, "time_unit", "v_max", "a_max", "j_max")
#: Statuses of a solved case.
SOLVED = ("exact", "converged")


def one_per_case(df: pd.DataFrame) -> pd.DataFrame:
    """One row per case where the run solved each with several solvers (the closed form and
    the iteration: one trajectory): the closed form's row, else the first solved one, in the
    order of the cases, with :data:`SOLVERS` naming every solver and its status
    (``"closed-form exact, fixed-point converged"``) and the ``method=`` part left out of its
    series.  A run of one solver is returned as it is."""
    if "method" not in df.columns or df["method"].nunique() < 2:
        return df
    key_cols = [c for c in (*KEY_COLUMNS, *components(via_count(df.columns))) if c in df.columns]
    key = pd.util.hash_pandas_object(df[key_cols], index=False).to_numpy()
    pref = np.where(df["method"].eq("closed-form"), 0, np.where(df["status"].isin(SOLVED), 1, 2))
    order = pd.DataFrame({"key": key, "pref": pref, "pos": np.arange(len(df))})
    first = order.groupby("key", sort=False)["pos"].transform("min")
    order = order.assign(first=first).sort_values(["first", "pref"], kind="stable")
    keep = order.drop_duplicates("key")["pos"].to_numpy()
    solvers = (df["method"].astype(str) + " " + df["status"].astype(str)).groupby(key, sort=False)
    named = solvers.agg(", ".join)
    out = df.iloc[keep].copy()
    out[SOLVERS] = named.loc[key[keep]].to_numpy()
    if "series" in out:
        series = out["series"].astype(str).str.replace(r"\s*method=\S+", "", regex=True)
        series = series.str.strip()
        out["series"] = series.where(series != "", out["case_id"].astype(str).str[:8])
    return out
