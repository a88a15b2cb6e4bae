"""Solving one chunk of cases: the rows of the results table and the profiles to record.

Pure apart from the optional recording file; runs inside a worker.  Cases that share solver
options are solved together with :func:`pipeline.solve_batch` (vectorized); metrics are
vectorized over the chunk; the baselines run through their registry
(:func:`pipeline.baselines.columns.baseline_columns`).  Nothing in a chunk raises: a case that
fails becomes a row with status ``"error"`` and its message, a baseline that fails sets its
own ``B_status``.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pandas as pd

from ..baselines.case import baseline_cases
from ..baselines.columns import baseline_columns, nan_metrics
from ..baselines.registry import BASELINES
from ..baselines.result import recording_times
from ..core.domain import INPUTS, VIA_INPUTS
from ..core.metrics import METRICS, MULTI_METRICS
from ..core.solvers import solve_batch
from ..design.rows import DESIGN_RESULTS, JOINT_SERIES, ROBOT_RESULTS, expand_designs
from ..errors import one_line
from ..limits import shortest_duration
from ..recording import CaseBlock, case_list, recordable_cases, write_chunk_recording
from ..recording.arm import ARM
from ..recording.signals import joint_profiles, joint_series_text, joint_signals
from ..study import KINDS
from ..study.schema import INVALID
from ..study.vias import via_arrays, via_count

__all__ = ["BASELINES", "INPUTS", "solve_chunk", "case_profiles", "solve_homotopy", "conform",
           "result_columns", "shard_columns",
           "FAULT_ENV"]

#: Fault injection for the runner's tests: a worker solving this case id kills itself (SIGKILL).
FAULT_ENV = "PIPELINE_FAULT_CASE"


_RESULTS = ("status", "message", "S_v", "zeta", "zeta_v", "r", "iterations",
            "predicted_iterations", "solve_time")
_LIMITS = ("t_s_ref", "t_v_ref", "limits_scale", "limits_status")
#: Result columns a kind of study (:data:`pipeline.study.KINDS`) adds before / after the
#: homotopy's own: a design study's rows are designs, a robot study's rows are joints of a
#: motion, a limits-first study's rows keep the times they were given.
_KIND_COLUMNS = {"design": (DESIGN_RESULTS, ()), "robot": (DESIGN_RESULTS + ROBOT_RESULTS, ()),
                 "limits": ((), _LIMITS)}
_STRINGS = {"case_id", "label", "series", "a_rule", "a_v_rule", "n_rule", "n_v_rule", "method",
            "status", "message", "continuity", "limits_status", "problem_id", "role",
            "design_message", "design_objective", "design_continuity", "design_rest",
            "design_minimize", "design_pareto", "design_tau_max", "design_time_unit", "robot",
            "joints", "joint_name", "slowest_joint"}
_INTEGERS = {"max_iter", "samples", "iterations", "sign_changes", "front_index",
             "design_evaluations", "design_front_size", "design_population",
             "design_generations", "design_seed", "joint"}


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}: one of {', '.join(KINDS)}")


#: Per via point results of ``k`` via points (``S_v_0`` ...; the one-via ``S_v, zeta_v, r`` NaN).
_VIA_RESULTS = ("S_v", "zeta_v", "r")


def _multi_columns(k: int) -> list[str]:
    """The result and metric columns ``k`` via points add: per via point ``S_v_j, zeta_v_j,
    r_j`` and :data:`pipeline.core.metrics.MULTI_METRICS` flattened (``v_peak_seg_1``, ``dv_tv_0``)
    after those of :data:`METRICS` (NaN where they name one via point)."""
    cols = [f"{n}_{j}" for n in _VIA_RESULTS for j in range(k)]
    for name in MULTI_METRICS:
        if name.endswith("_seg"):
            cols += [f"{name}_{s}" for s in range(k + 1)]
        elif name in _PER_VIA:
            cols += [f"{name}_{j}" for j in range(k)]
    return cols


#: :data:`MULTI_METRICS` given per via point (the others: per segment ``_seg`` or overall).
_PER_VIA = ("dv_tv", "da_tv", "dj_tv", "continuity")


def result_columns(baselines: dict | None, kind: str = "cases", k: int = 0) -> list[str]:
    """Columns a chunk adds to its cases, in order, for the given baselines and study kind
    (``k > 0``: a study of ``k`` via points, :mod:`pipeline.study.vias`)."""
    before, after = _KIND_COLUMNS.get(kind, ((), ()))
    cols = [*before, *_RESULTS, *after, *METRICS, *(_multi_columns(k) if k else ())]
    for name, method in BASELINES.items():
        if (baselines or {}).get(name):
            cols += method.result_columns()
    return cols


def shard_columns(input_columns, baselines: dict | None, kind: str = "cases") -> list[str]:
    """The columns of every results shard of a study, in order (what :func:`conform` makes):
    the manifest keeps them, and a resumed run or a report checks each shard against them.  The
    cases' ``invalid`` marker (``[grid] invalid = "skip"``) is not a column of the results."""
    input_columns = [c for c in input_columns if c != INVALID]
    return list(dict.fromkeys([*input_columns,
                               *result_columns(baselines, kind, via_count(input_columns))]))


def conform(rows: pd.DataFrame, input_columns, baselines: dict | None,
            kind: str = "cases") -> pd.DataFrame:
    """The fixed schema of a results shard: every column present, in order, with one dtype
    (strings, nullable Int64, float64), so shards with failed rows concatenate cleanly."""
    out = {}
    for col in shard_columns(input_columns, baselines, kind):
        v = rows[col] if col in rows else pd.Series([pd.NA] * len(rows), index=rows.index)
        if col == "design_no_overshoot":
            out[col] = v.astype("boolean")
        elif (col in _STRINGS or col.endswith(("_status", "_continuity", "_note", "_end_condition"))
              or col.startswith("continuity_")):
            out[col] = v if _is_str(v) else v.astype(object).where(v.notna(), "").astype(str)
        elif col in _INTEGERS or col.endswith("_sign_changes"):
            if v.dtype == np.int64:  # the common case, without pandas' per-value coercion
                out[col] = pd.arrays.IntegerArray(v.to_numpy(), np.zeros(len(v), bool))
            else:
                out[col] = pd.to_numeric(v, errors="coerce").astype("Int64")
        elif v.dtype == np.float64:
            out[col] = v.to_numpy()
        else:
            out[col] = pd.to_numeric(v, errors="coerce").astype("float64")
    return pd.DataFrame(out, index=rows.index)


def _is_str(v: pd.Series) -> bool:
    """A column that already is strings without missing values (conform's common case)."""
    return pd.api.types.is_string_dtype(v.dtype) and v.dtype != object and not v.isna().any()


def solve_homotopy(group: pd.DataFrame):
    """Solve one group of cases with equal solver options (rows of a study's cases or of a
    results table); returns (BatchSolution, seconds)."""
    first = group.iloc[0]
    inputs = {k: group[k].to_numpy(float) for k in INPUTS}
    unit = group["time_unit"].to_numpy(float) if "time_unit" in group else None
    if unit is not None and (unit != 1.0).any():  # the model in t / time_unit (else as before)
        inputs["time_unit"] = unit
    s_v0 = group["s_v0"].to_numpy(float)
    k = via_count(group.columns)
    if k:  # k via points: (N, k) via inputs, one start value for every S_j
        inputs.update(via_arrays(group, k))
        s_v0 = np.repeat(s_v0[:, None], k, axis=1)
    t0 = time.perf_counter()
    b = solve_batch(inputs, method=first["method"], tol=float(first["tol"]),
                    max_iter=int(first["max_iter"]), s_v0=s_v0)
    return b, time.perf_counter() - t0


def _fault_injection(case_ids) -> None:
    target = os.environ.get(FAULT_ENV)
    if target and target in set(case_ids):
        os.kill(os.getpid(), signal.SIGKILL)


#: The baselines that retime with toppra (imported on their first case: toppra imports matplotlib).
_TOPPRA = ("toppra_path", "toppra_waypoints")


def preload(study) -> None:
    """Import what the study's cases import on first use, once, before a process pool forks
    its workers: toppra (with the matplotlib it imports) for its baselines and a robot's
    motions, pymoo for a design's front.  Each worker would import them again, ~0.6 s of CPU
    apiece."""
    if study.robot is not None or any((study.baselines or {}).get(m) for m in _TOPPRA):
        from ..baselines.toppra_setup import toppra_classes

        toppra_classes()
    if (study.design or {}).get("pareto"):
        from ..design.front import nsga2_modules

        nsga2_modules()


def solve_chunk(cases: pd.DataFrame, baselines: dict | None = None,
                recording: tuple[str, str] | None = None, kind: str = "cases", *,
                blueprint: bool = True) -> pd.DataFrame:
    """Solve a chunk of cases (rows of :meth:`pipeline.study.Study.cases`).

    Parameters
    ----------
    cases : pandas.DataFrame
        One row per case: ``case_id``, the model inputs, ``method, tol, max_iter, s_v0,
        samples`` and any other columns (kept as they are).
    baselines : dict of str to bool
        Which of :data:`BASELINES` to compute.
    recording : (path, recording_id) or None
        Write the chunk's profiles and traces to this ``.rrd`` file (atomically).  A case that
        cannot be recorded is left out of it and its row gets status ``"error"`` with the
        reason (:func:`pipeline.recording.recordable_cases`).
    kind : str
        The study's kind (:data:`pipeline.study.KINDS`): a design or robot study's cases are
        problems, designed first; a limits study's get their shortest feasible times first.
    blueprint : bool
        Embed the viewer's default layout in the recording (~120 KB a file).

    Returns
    -------
    pandas.DataFrame
        The input columns plus ``status, message, S_v, zeta, zeta_v, r, iterations,
        predicted_iterations, solve_time``, the homotopy's metrics and every requested
        baseline's ``B_duration, B_ratio, B_status`` and ``B_<metric>`` columns.
    """
    _check_kind(kind)
    _fault_injection(cases["case_id"])
    columns = [c for c in cases.columns if c != INVALID]  # [grid] invalid = "skip"
    skipped = cases[INVALID].ne("").to_numpy() if INVALID in cases else np.zeros(len(cases), bool)
    solved = cases[~skipped][columns] if skipped.any() or INVALID in cases else cases
    rows, recs = (_solve(solved, baselines, kind, record=recording is not None) if len(solved)
                  else (solved, []))
    if skipped.any():
        rows = _with_invalid(cases, skipped, rows, columns, kind)
    rows = conform(rows, columns, baselines, kind)
    if recording is not None:
        path, recording_id = recording
        recs, checked = _recordable(rows, recs)
        write_chunk_recording(path, recording_id, recs, blueprint=blueprint, checked=checked)
    return rows


def _recordable(rows: pd.DataFrame, recs) -> tuple:
    """The recordings that can be written and their checked contents
    (:func:`pipeline.recording.recordable_cases`); a case whose recording cannot (times beyond
    what Rerun holds, say) is left out and its row (every row of it) becomes an ``"error"``
    saying why, so that one case does not cost its chunk's recording."""
    keep, checked, problems = recordable_cases(recs)
    for case_id, problem in problems.items():
        mine = rows["case_id"] == case_id
        rows.loc[mine, "status"] = "error"
        rows.loc[mine, "message"] = f"not recorded: {problem}"
    return keep, checked


def case_profiles(cases: pd.DataFrame, baselines: dict | None = None):
    """Rows and :class:`pipeline.recording.CaseRecording` (profiles, traces) of some cases.

    For reports and notebooks: the same computation as :func:`solve_chunk` for the cases as
    they are (kind ``"cases"``: a results table's rows hold the designed shapes and the
    limits-first times already), nothing written.  ``cases`` needs the input columns of
    :func:`solve_chunk` (a results table has them).
    """
    rows, recs = _solve(cases, baselines, "cases", record=True)
    return rows, case_list(recs)


def _apply_limits(cases: pd.DataFrame) -> pd.DataFrame:
    """Limits-first: replace t_s, t_v (and rule-resolved shapes) by the shortest feasible."""
    cases = cases.copy()
    rules = {k: cases[f"{k}_rule"].to_numpy(object) if f"{k}_rule" in cases
             else np.full(len(cases), "") for k in ("a", "a_v", "n", "n_v")}
    scale, params, status = shortest_duration(
        {k: cases[k].to_numpy(float) for k in INPUTS}, rules, cases["v_max"].to_numpy(float),
        cases["a_max"].to_numpy(float), cases["j_max"].to_numpy(float))
    cases["t_s_ref"] = cases["t_s"].to_numpy(float)
    cases["t_v_ref"] = cases["t_v"].to_numpy(float)
    cases["limits_scale"] = scale
    cases["limits_status"] = status
    found = np.isfinite(scale)
    for k in INPUTS:
        cases.loc[found, k] = params[k][found]
    return cases


def _solve(cases, baselines, kind, record):
    baselines = {k: bool(v) for k, v in (baselines or {}).items() if v}
    cases, failed = cases.reset_index(drop=True), cases.iloc[:0]
    if kind in ("design", "robot"):
        cases, failed = expand_designs(cases)
    elif kind == "limits":
        cases = _apply_limits(cases)
    parts = [(_error_rows(failed, None), [])] if len(failed) else []
    for _, group in cases.groupby(["method", "tol", "max_iter"], sort=False):
        parts.append(_solve_group(group.reset_index(drop=True), baselines, kind == "limits",
                                  record))
    if len(parts) == 1:  # one group of solver options and nothing failed: already in order
        return parts[0][0].reset_index(drop=True), parts[0][1]
    rows = pd.concat([p[0] for p in parts], ignore_index=True)
    order = {cid: k for k, cid in enumerate(pd.concat([failed["case_id"], cases["case_id"]]))}
    rows = rows.sort_values("case_id", key=lambda s: s.map(order), kind="stable")
    rows = rows.reset_index(drop=True)
    if not record:
        return rows, []
    recs = {r.case_id: r for p in parts for r in case_list(p[1])}
    return rows, [recs[c] for c in rows["case_id"] if c in recs]


def _solve_group(group: pd.DataFrame, baselines: dict, limits: bool, record: bool):
    N = len(group)
    try:
        b, seconds = solve_homotopy(group)
    except Exception as err:
        if N == 1:
            return _error_rows(group, one_line(err)), []
        # isolate the failing cases: solve one by one
        parts = [_solve_group(group.iloc[[k]].reset_index(drop=True), baselines, limits, record)
                 for k in range(N)]
        return (pd.concat([p[0] for p in parts], ignore_index=True),
                [r for p in parts for r in case_list(p[1])])
    p = b.inputs
    ok = b.status != "infeasible"
    m = nan_metrics(N)
    if b.multi:
        m.update(_multi_metrics(b, ok))
        status, message = _checked_multi(b.status.astype(object), b.messages(), m, b.k)
    else:
        if ok.any():
            mm = b.subset(ok).metrics()
            for k in METRICS:
                m[k][ok] = mm[k]
        status, message = _checked_metrics(b.status.astype(object), b.messages(), m, p["via"])
    if limits:  # no duration meets the limits: the row answers nothing (its t_s is the given one)
        none = group["limits_status"].astype(str).str.startswith("no feasible").to_numpy()
        status[none] = "infeasible"
        message[none] = "limits: " + group["limits_status"][none].astype(str)
    per_via = {}
    if b.multi:  # k via points: S_v_j, zeta_v_j, r_j; the one-via columns NaN
        per_via = {f"{n}_{j}": getattr(b, n)[:, j] for n in _VIA_RESULTS for j in range(b.k)}
    one = {n: np.full(N, np.nan) if b.multi else getattr(b, n) for n in _VIA_RESULTS}
    cols = dict(
        status=status, message=message,
        S_v=one["S_v"], zeta=b.zeta, zeta_v=one["zeta_v"], r=one["r"], iterations=b.iterations,
        predicted_iterations=b.predicted, solve_time=np.full(N, seconds / N),
    )
    cols.update(per_via)
    cols.update(m)
    profiles = {}
    if record:
        t = _recording_times(p, int(group["samples"].iloc[0]))
        profiles["homotopy"] = (t, b.profiles(t, compiled=True))  # float32 in the recording
    per_case = {}
    if baselines:
        c, per_case = baseline_columns(baseline_cases(group, b, m, np.full(N, limits)), group,
                                       baselines, record)
        cols.update(c)
    rows = pd.concat([group, pd.DataFrame(cols)], axis=1)
    recs = _recordings(group, rows, b, profiles, per_case) if record else []
    return rows, recs


def _recording_times(p: dict, samples: int) -> np.ndarray:
    """:func:`recording_times` with every via time of ``k`` via points (left limits)."""
    t_v = np.asarray(p["t_v"], float)
    if t_v.ndim == 1:
        return recording_times(t_v, p["t_s"], samples)
    return np.sort(np.concatenate([recording_times(t_v[:, 0], p["t_s"], samples), t_v[:, 1:]],
                                  axis=1), axis=1)


def _multi_metrics(b, ok) -> dict:
    """:data:`MULTI_METRICS` of ``k`` via points as columns (:func:`_multi_columns`): the
    overall values under their :data:`METRICS` names, ``continuity`` the weakest class of the
    via points; the metrics :data:`METRICS` gives per one via point stay NaN."""
    N, k = len(ok), b.k
    results = {f"{n}_{j}" for n in _VIA_RESULTS for j in range(k)}
    out = {c: np.full(N, "-", object) if c.startswith("continuity") else np.full(N, np.nan)
           for c in _multi_columns(k) if c not in results}
    if not ok.any():
        return out
    mm = b.subset(ok).metrics()
    for name, v in mm.items():
        v = np.asarray(v)
        if v.ndim == 1:
            if name in out or name in METRICS:
                out[name] = np.full(N, np.nan) if name not in out else out[name]
                out[name][ok] = v
            continue
        for j in range(v.shape[1]):
            out[f"{name}_{j}"][ok] = v[:, j]
    cont = np.full(N, "-", object)
    cont[ok] = [min(row) for row in mm["continuity"].tolist()]  # "C0" < "C1" < "C2"
    out["continuity"] = cont
    return out


def _checked_multi(status, message, m, k):
    """:func:`_checked_metrics` of ``k`` via points: every numeric column of
    :func:`_multi_metrics` must be finite."""
    solved = np.isin(status, ("exact", "converged"))
    names = [c for c in m if not c.startswith("continuity") and c not in METRICS
             or c in ("q_max", "q_min", "overshoot", "v_peak", "a_peak", "j_peak")]
    bad = np.stack([~np.isfinite(np.asarray(m[c], float)) for c in names], axis=1)
    for i in np.flatnonzero(solved & bad.any(axis=1)):
        status[i] = "inaccurate"
        message[i] = f"inaccurate: {names[bad[i].argmax()]} is not finite"
    return status, message


#: Metrics a point-to-point case (no via point) has none of: NaN there by definition.
_VIA_METRICS = ("overshoot_2", "v_peak_2", "a_peak_2", "j_peak_2", "dv_tv", "da_tv", "dj_tv")


def _checked_metrics(status, message, m, via):
    """A solved case (``exact``/``converged``) is ``inaccurate`` when a metric it has is not
    finite: its numbers cannot be trusted even though it passes its waypoints."""
    solved = np.isin(status, ("exact", "converged"))
    names = [k for k in METRICS if k != "continuity"]
    bad = np.stack([~np.isfinite(np.asarray(m[k], float)) for k in names], axis=1)
    bad[np.ix_(np.isnan(via), [names.index(k) for k in _VIA_METRICS])] = False
    # an acceleration that jumps at t_v (C1, C0) has an unbounded jerk cost: a fact, not a failure
    bad[:, names.index("jerk_cost")] &= ~(np.asarray(m["jerk_cost"], float) == np.inf)
    for i in np.flatnonzero(solved & bad.any(axis=1)):
        status[i] = "inaccurate"
        message[i] = f"inaccurate: {names[bad[i].argmax()]} is not finite"
    return status, message


def _recordings(group, rows, b, profiles, per_case):
    """The recordings of the group's cases: the homotopy's profiles (``profiles``: arrays over
    the group; with ``k`` via points each t_j once from each side, :func:`_one_per_side`), each
    baseline's (``per_case``: one per case), the waypoints, the info (:func:`_info_columns`,
    :func:`_columns`) and the traces; a robot study's joints are named by joint and carry their
    torques and tracking errors.  A :class:`pipeline.recording.CaseBlock` (written from its
    arrays) when the cases have nothing of their own (no baselines, traces, via points from
    both sides or robot signals), else a :class:`pipeline.recording.CaseRecording` each."""
    block = CaseBlock(  # an infeasible case (non-finite samples) has no profile
        case_ids=[str(c) for c in group["case_id"]],  # one pass, not per cell
        info=_columns(rows, [k for k in _info_columns(b.k if b.multi else 0) if k in rows]),
        profiles=dict(profiles), waypoints=_waypoints(b.inputs))
    robot = JOINT_SERIES in rows  # a robot study's joints: named by joint, with their signals
    sides = b.multi and "homotopy" in profiles  # k via points: each t_j from both sides
    if not (robot or sides or per_case or any(tr is not None for tr in b.traces)):
        return block  # written from its arrays
    out = block.cases()
    if robot:  # one pass per column, not per cell
        joints = {c: rows[c].tolist() for c in ("joint_name", "problem_id", JOINT_SERIES,
                                                 "joint_tau_max", "samples")}
    right = b.profiles(b.inputs["t_v"], side="right") if sides else None  # (4, N, k)
    for i, rec in enumerate(out):
        prof, info = rec.profiles, rec.info
        if right is not None and "homotopy" in prof:
            prof["homotopy"] = _one_per_side(*prof["homotopy"], b.inputs["t_v"][i], right[:, i])
        for name, profs in per_case.items():
            if profs[i] is not None:
                prof[name] = profs[i]
        if robot:
            rec.joint = str(joints["joint_name"][i])
            info["series"] = joint_series_text(info.get("series"), rec.joint,
                                               joints["problem_id"][i])
            series = joints[JOINT_SERIES][i]
            if isinstance(series, dict):
                rec.signals = joint_signals(series, float(joints["joint_tau_max"][i]),
                                            int(joints["samples"][i]))
                prof.update(joint_profiles(series, int(joints["samples"][i])))
                rec.arm = series.get(ARM)
        rec.trace = b.traces[i]
    return out


#: numpy scalars ``DataFrame.to_dict`` gives as Python scalars (``float``, ``int``, ``bool``).
_NUMPY_SCALARS = (np.floating, np.integer, np.bool_)


def _columns(rows: pd.DataFrame, columns: list[str]) -> dict[str, list]:
    """``rows[columns]`` as a list per column, the values ``to_dict("records")`` gives without
    its per-cell cost (``tolist``: Python scalars, NaN and NA as they are; numpy scalars an
    object column holds made Python scalars, as ``to_dict`` does)."""
    out = {}
    for c in columns:
        v = rows[c].tolist()
        if any(issubclass(t, _NUMPY_SCALARS) for t in set(map(type, v))):
            v = [x.item() if isinstance(x, _NUMPY_SCALARS) else x for x in v]
        out[c] = v
    return out


#: What the recording's info shows of a case (:func:`_info_columns`).
_INFO = ("label", "series", *INPUTS, "time_unit", "method", "status", "S_v", "zeta", "zeta_v", "r",
         "iterations", "overshoot", "v_peak", "a_peak", "j_peak", "continuity")


def _info_columns(k: int) -> list[str]:
    """The info columns of a case: :data:`_INFO`, with ``k`` via points each per-via column
    (``via``, ``t_v``, ``n_v``, ``a_v``, ``S_v``, ``zeta_v``, ``r``) as its ``k`` columns
    ``via_0 ..`` and ``continuity_0 ..`` before the weakest class ``continuity``."""
    if not k:
        return list(_INFO)
    per_via = (*VIA_INPUTS, *_VIA_RESULTS)
    out = []
    for c in _INFO:
        if c in per_via or c == "continuity":
            out += [f"{c}_{j}" for j in range(k)]
        if c not in per_via:
            out.append(c)
    return out


def _waypoints(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Times and positions of every case's waypoints, ``(N, k + 2)`` each: ``0, t_1 .. t_k,
    t_s`` and ``q0, theta_1 .. theta_k, S_f`` (a point-to-point case's via position NaN)."""
    t_v, via = (np.asarray(p[c], float) for c in ("t_v", "via"))
    t_v, via = (x if x.ndim == 2 else x[:, None] for x in (t_v, via))
    t_s, q0, final = (np.asarray(p[c], float)[:, None] for c in ("t_s", "q0", "final"))
    return (np.concatenate([np.zeros_like(t_s), t_v, t_s], axis=1),
            np.concatenate([q0, via, final], axis=1))


def _one_per_side(t: np.ndarray, Y: np.ndarray, t_v: np.ndarray, right: np.ndarray):
    """A profile of ``k`` via points sampled at each ``t_j`` exactly twice, its left limit
    then its right limit (``right``: ``(4, k)``), as a path samples it: a jump is drawn
    vertically.  Grid samples that the recording cannot tell from ``t_j`` (the same
    nanosecond) are dropped, so a ``t_j`` on the uniform grid is not recorded three times."""
    ns, at = (np.trunc(x * 1e9) for x in (t, t_v))
    first = np.zeros(t.size, bool)
    first[np.searchsorted(t, t_v, side="left")] = True  # t sorted: the left limit at t_j
    keep = ~np.isin(ns, at) | (first & np.isin(t, t_v))
    t, Y = t[keep], Y[:, keep]
    at = np.searchsorted(t, t_v, side="right")
    return np.insert(t, at, t_v), np.insert(Y, at, right, axis=1)


def _with_invalid(cases: pd.DataFrame, skipped: np.ndarray, rows: pd.DataFrame,
                  columns: list, kind: str) -> pd.DataFrame:
    """The solved rows and, in case order, a row per case outside the domain (``[grid]
    invalid = "skip"``): status ``invalid``, the message, its inputs as given (a rule that
    could not be met NaN) and every result empty (:func:`conform` fills NaN and "")."""
    bad = cases[skipped][columns].reset_index(drop=True)
    bad["status"], bad["message"] = "invalid", cases[INVALID][skipped].to_numpy(object)
    if kind in ("design", "robot"):  # the rows are a problem's designs (and joints)
        bad["problem_id"] = bad["case_id"]
    order = {cid: k for k, cid in enumerate(cases["case_id"])}
    out = pd.concat([bad, rows], ignore_index=True) if len(rows) else bad
    key = "problem_id" if "problem_id" in out else "case_id"
    out = out.sort_values(key, key=lambda s: s.map(order), kind="stable")
    return out.reset_index(drop=True)


def _error_rows(group, message):
    """Rows with status ``"error"``; ``message`` None keeps each row's own ``message``."""
    N = len(group)
    group = group.reset_index(drop=True)
    if message is None:
        message = group.pop("message").to_numpy(object)
    cols = dict(status=np.full(N, "error", object), message=np.full(N, message, object))
    for k in ("S_v", "zeta", "zeta_v", "r", "iterations", "predicted_iterations", "solve_time"):
        cols[k] = np.full(N, np.nan)
    cols.update(nan_metrics(N))
    return pd.concat([group, pd.DataFrame(cols)], axis=1)
