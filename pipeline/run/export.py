"""A run's motions out to a robot: the chosen cases re-solved from their stored rows and
sampled at a control rate.

The rows of the results table hold every input a case was solved with (a design's shapes, a
limits-first case's times), so the homotopy is solved again by the run's own code
(:func:`pipeline.run.cases.solve_homotopy`), exactly, and sampled at ``k / rate``
(:func:`pipeline.core.sampling.rate_times`): not read from the recordings, which hold
``[sampling] samples`` points.  A 1-DOF baseline runs again through its registry entry on the
same case (the homotopy's peaks from the row as its limits, as in the run); a robot study's
case is a motion, all its joints, and its other trajectories (Williams per joint, toppra's and
ruckig's multi-DOF motions) come from :func:`pipeline.design.motion.motion_reference`.
Positions are degrees in 1-DOF studies and the robot file's unit (radians) in robot studies.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..baselines.case import baseline_cases
from ..baselines.registry import BASELINES
from ..baselines.result import TRUSTED
from ..core.domain import INPUTS
from ..core.metrics import METRICS
from ..core.sampling import rate_times
from ..design.motion import TRAJECTORIES, motion_reference
from ..design.vias import column, columns, gather, row_count
from ..errors import UsageError
from ..robot.robots import load_robot
from .cases import solve_homotopy

__all__ = ["Motion", "OK_STATUS", "ONE_DOF_UNITS", "methods_of", "motion_ids", "export_motions"]

#: Statuses of a case with a trajectory to export.
OK_STATUS = ("exact", "converged")
#: The unit of positions in a 1-DOF study (the article's degrees).
ONE_DOF_UNITS = "deg"


@dataclass
class Motion:
    """One exported case: samples ``P`` (4, dof, m) of ``q, v, a, j`` at times ``t`` (m,).

    ``case_id`` is the case's (a robot study's: the motion's, its rows' ``problem_id``),
    ``joint_names`` one per joint (1-DOF: ``["joint"]``), ``units`` of positions (``deg``,
    ``rad``), ``duration`` the motion's (s, the last of ``t``) and ``status`` the solver's or
    the baseline's."""

    case_id: str
    method: str
    joint_names: list
    units: str
    duration: float
    status: str
    t: np.ndarray
    P: np.ndarray


def _robot(df: pd.DataFrame) -> bool:
    """A robot study's table: rows are the joints of motions."""
    return "joint_name" in df and "problem_id" in df


def methods_of(df: pd.DataFrame) -> list[str]:
    """The methods of a run that have a trajectory: the homotopy, and every profile baseline
    the study ran (1-DOF), or the motion's trajectories it computed (robot)."""
    if _robot(df):
        return [m for m in TRAJECTORIES if m in ("homotopy", "williams")
                or df.get(f"robot_{m}_status", pd.Series([""])).astype(str).ne("").any()]
    return ["homotopy", *(n for n, m in BASELINES.items() if m.profile and f"{n}_status" in df)]


def motion_ids(df: pd.DataFrame, ids) -> list[str]:
    """The cases ``ids`` names, in order without repeats: a robot study's joint rows stand for
    their motion (``problem_id``)."""
    if not _robot(df):
        return list(dict.fromkeys(ids))
    of = dict(zip(df["case_id"], df["problem_id"], strict=True))
    return list(dict.fromkeys(of.get(c, c) for c in ids))


def _rows_of(df: pd.DataFrame, case_id: str) -> pd.DataFrame:
    key = "problem_id" if _robot(df) else "case_id"
    rows = df[df[key] == case_id]
    return rows.sort_values("joint") if _robot(df) else rows


def export_motions(df: pd.DataFrame, ids, method: str, rate: float) -> list[Motion]:
    """The cases ``ids`` of a results table (:func:`motion_ids`) by ``method`` sampled at
    ``rate`` (Hz).

    Raises
    ------
    UsageError
        An unknown case id, a case without a trajectory (its status), a method the study did
        not run or one without a trajectory on a case, a bad rate; one line each.
    """
    known = methods_of(df)
    if method not in known:
        every = (TRAJECTORIES if _robot(df) else
                 ["homotopy", *(n for n, m in BASELINES.items() if m.profile)])
        if method in BASELINES and not BASELINES[method].profile and not _robot(df):
            raise UsageError(f"--method {method}: a duration only, no trajectory (this run has "
                             f"{', '.join(known)})")
        if method in every:
            raise UsageError(f"--method {method}: the study did not run it (this run has "
                             f"{', '.join(known)})")
        raise UsageError(f"--method {method}: no such method (one of {', '.join(known)})")
    rate_times(1.0, rate)  # a bad rate is one line before anything is solved
    out = []
    for case_id in motion_ids(df, ids):
        rows = _rows_of(df, case_id)
        if rows.empty:
            raise UsageError(f"--case {case_id}: no such case ({df['case_id'].size} rows)")
        bad = rows[~rows["status"].isin(OK_STATUS)]
        if len(bad):
            r = bad.iloc[0]
            why = f": {r['message']}" if str(r.get("message", "")) else ""
            raise UsageError(f"--case {case_id}: status {r['status']}, no trajectory{why}")
        make = _motion if _robot(df) else _case
        m = make(rows.reset_index(drop=True), case_id, method, rate)
        if not np.isfinite(m.P).all():
            raise UsageError(f"--case {case_id}: --method {method} gives non-finite samples")
        out.append(m)
    return out


def _homotopy_samples(rows: pd.DataFrame, duration: float, rate: float):
    """The rows solved as the run solved them, sampled: ``t`` (m,), ``P`` (4, N, m); right
    limits at the via times (what a controller holds from a sample on)."""
    b, _ = solve_homotopy(rows)
    t = rate_times(duration, rate)
    return t, b.profiles(np.broadcast_to(t, (len(rows), t.size)), side="right", order=3)


def _case(rows: pd.DataFrame, case_id: str, method: str, rate: float) -> Motion:
    """A 1-DOF case by the homotopy or a baseline."""
    row = rows.iloc[0]
    if method == "homotopy":
        t, P = _homotopy_samples(rows, float(row["t_s"]), rate)
        return Motion(case_id, method, ["joint"], ONE_DOF_UNITS, float(t[-1]), str(row["status"]),
                      t, P)
    b, _ = solve_homotopy(rows)
    # the homotopy's metrics as the run gave them to its baselines (the fixed-time ones read
    # its end state, continuity and jerk_cost, not its peaks alone)
    peaks = {k: rows[k].to_numpy() for k in METRICS if k in rows}
    limits_first = np.full(len(rows), "limits_status" in rows)  # a limits study's, as the run
    (result,) = BASELINES[method].results(baseline_cases(rows, b, peaks, limits_first))
    if result.status not in TRUSTED:
        raise UsageError(f"--method {method}: case {case_id} has no trajectory (status "
                         f"{result.status})")
    t = rate_times(result.duration, rate)
    return Motion(case_id, method, ["joint"], ONE_DOF_UNITS, float(t[-1]), result.status, t,
                  result.evaluate(t)[:, None, :])


def _motion(rows: pd.DataFrame, case_id: str, method: str, rate: float) -> Motion:
    """A robot study's motion (its joint rows in joint order) by one of its trajectories."""
    row = rows.iloc[0]
    names = rows["joint_name"].astype(str).tolist()
    robot = load_robot(row["robot"])
    if method == "homotopy":
        t, P = _homotopy_samples(rows, float(row["t_s"]), rate)
        return Motion(case_id, method, names, robot.units, float(t[-1]), str(row["status"]), t, P)
    status = str(row.get(f"robot_{method}_status", "ok"))
    if method != "williams" and status not in TRUSTED:
        raise UsageError(f"--method {method}: case {case_id} has no trajectory (status {status})")
    k = row_count(row)
    params = [gather({c: r[c] for c in (*INPUTS, *columns(k))}, k)
              for r in rows.to_dict("records")]
    t_v = [float(row[column("t_v", j)]) for j in range(k)] if k else float(row["t_v"])
    unit = float(row.get("time_unit", 1.0))
    joints = json.loads(row["joints"])
    duration, f = motion_reference(method, params, t_v, float(row["t_s"]), waypoints=joints,
                                   time_unit=None if unit == 1.0 else unit, robot=robot)
    t = rate_times(duration, rate)
    return Motion(case_id, method, names, robot.units, float(t[-1]), status, t, f(t, order=3))
