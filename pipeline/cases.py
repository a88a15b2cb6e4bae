"""Solving one chunk of cases: the rows of the results table and the profiles to record.

Pure apart from the optional recording file; runs inside a worker.  Cases that share solver
options are solved together with :func:`pipeline.solve_batch` (vectorized); metrics are
vectorized over the chunk; the toppra and ruckig baselines run per case.  Nothing in a chunk
raises: a case that fails becomes a row with status ``"error"`` and its message, a baseline
that fails sets its own ``B_status``.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pandas as pd

from .baselines.williams import polynomial_profile, williams_coefficients
from .metrics import METRICS, trajectory_metrics
from .paths import case_path
from .solvers import solve_batch

__all__ = ["BASELINES", "INPUTS", "solve_chunk", "case_profiles", "conform", "result_columns", "FAULT_ENV"]

INPUTS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")
BASELINES = ("williams", "toppra_path", "toppra_waypoints", "optimal_path", "ruckig")
#: Fault injection for the runner's tests: a worker solving this case id kills itself (SIGKILL).
FAULT_ENV = "PIPELINE_FAULT_CASE"


_RESULTS = ("status", "message", "S_v", "zeta", "zeta_v", "r", "iterations",
            "predicted_iterations", "solve_time")
_LIMITS = ("t_s_ref", "t_v_ref", "limits_scale", "limits_status")
#: Columns of design studies: each problem (a study case) becomes its reference row (the
#: shapes given, if any), its best design and the points of its front, sharing ``problem_id``.
DESIGN_RESULTS = ("problem_id", "role", "front_index", "design_status", "design_message",
                  "design_objective", "design_value", "design_evaluations", "design_seconds")
#: Columns of robot studies (one row per joint; the motion's columns repeated on each).
ROBOT_RESULTS = ("joint", "joint_name", "joint_v_max", "joint_a_max", "joint_j_max",
                 "slowest_joint", "robot_toppra_duration", "robot_toppra_ratio",
                 "robot_toppra_status", "robot_lower_bound")
_STRINGS = {"case_id", "label", "a_rule", "a_v_rule", "n_rule", "n_v_rule", "method", "status",
            "message", "continuity", "limits_status", "problem_id", "role", "design_message",
            "design_objective", "design_continuity", "design_rest", "design_minimize",
            "design_pareto", "robot", "joints", "joint_name", "slowest_joint"}
_INTEGERS = {"max_iter", "samples", "iterations", "sign_changes", "front_index",
             "design_evaluations", "design_front_size", "design_population",
             "design_generations", "design_seed", "joint"}


def _limits_first(cases: pd.DataFrame) -> np.ndarray:
    """Rows in limits-first mode (joint limits given instead of a fixed t_s)."""
    if "v_max" not in cases:
        return np.zeros(len(cases), bool)
    return np.isfinite(pd.to_numeric(cases["v_max"], errors="coerce").to_numpy(float))


def result_columns(baselines: dict | None, limits: bool = False, design: bool = False,
                   robot: bool = False) -> list[str]:
    """Columns a chunk adds to its cases, in order, for the given baselines and study kind."""
    cols = [*(DESIGN_RESULTS if design else ()), *(ROBOT_RESULTS if robot else ()), *_RESULTS,
            *(_LIMITS if limits else ()), *METRICS]
    for name in BASELINES:
        if (baselines or {}).get(name):
            cols += [f"{name}_duration", f"{name}_ratio", f"{name}_status"]
            if name.startswith("toppra"):
                cols.append(f"{name}_gridpoints")
            if name in ("toppra_path", "toppra_waypoints", "ruckig"):
                cols.append(f"{name}_solve_time")
            if name == "ruckig":
                cols.append("ruckig_via_velocity")
            if name != "optimal_path":
                cols += [f"{name}_{m}" for m in METRICS]
    return cols


def conform(rows: pd.DataFrame, input_columns, baselines: dict | None) -> pd.DataFrame:
    """The fixed schema of a results shard: every column present, in order, with one dtype
    (strings, nullable Int64, float64), so shards with failed rows concatenate cleanly."""
    out = {}
    limits = bool(_limits_first(rows).any())
    kinds = {"design": "design_continuity" in rows, "robot": "robot" in rows}
    for col in [*input_columns, *result_columns(baselines, limits, **kinds)]:
        v = rows[col] if col in rows else pd.Series([pd.NA] * len(rows), index=rows.index)
        if col == "design_no_overshoot":
            out[col] = v.astype("boolean")
        elif col in _STRINGS or col.endswith("_status") or col.endswith("_continuity"):
            out[col] = v.astype(object).where(v.notna(), "").astype(str)
        elif col in _INTEGERS or col.endswith("_sign_changes"):
            out[col] = pd.to_numeric(v, errors="coerce").astype("Int64")
        else:
            out[col] = pd.to_numeric(v, errors="coerce").astype("float64")
    return pd.DataFrame(out, index=rows.index)


def _metric_columns(prefix: str, m: dict) -> dict:
    return {f"{prefix}{k}": np.asarray(v) for k, v in m.items()}


def _nan_metrics(N: int) -> dict:
    return {k: np.full(N, "-", dtype=object) if k == "continuity" else np.full(N, np.nan)
            for k in METRICS}


def _homotopy(group: pd.DataFrame):
    """Solve one group of cases with equal solver options; returns (BatchSolution, seconds)."""
    first = group.iloc[0]
    t0 = time.perf_counter()
    b = solve_batch(
        {k: group[k].to_numpy(float) for k in INPUTS}, method=first["method"],
        tol=float(first["tol"]), max_iter=int(first["max_iter"]),
        s_v0=group["s_v0"].to_numpy(float),
    )
    return b, time.perf_counter() - t0


def _sample_times(t_v, t_s, samples):
    """``samples`` times on [0, t_s] plus t_v itself (left limit), per case: (N, samples + 1)."""
    t = np.linspace(0.0, 1.0, samples)[None, :] * t_s[:, None]
    t = np.concatenate([t, np.where(np.isnan(t_v), t_s, t_v)[:, None]], axis=1)
    return np.sort(t, axis=1)


def _profile_function(result):
    """A per-case baseline result (toppra or ruckig) as a metrics profile function."""
    def f(t, side):
        return np.stack([result.evaluate(row) for row in t], axis=1)
    return f


def _per_case_baseline(name, rows, homotopy_metrics, b, record, paths):
    """toppra / optimum / ruckig for every case: columns dict and per-case profiles.

    ``paths`` caches each case's path samples (shared by ``toppra_path`` and ``optimal_path``).
    """
    from .baselines import optimum, retime

    N = len(rows)
    out = {f"{name}_duration": np.full(N, np.nan), f"{name}_status": np.full(N, "", object)}
    mets = _nan_metrics(N)
    extra = {}
    profiles: list = [None] * N
    for i in range(N):
        r = rows.iloc[i]
        limits = bool(_limits_first(rows.iloc[[i]])[0])
        v_max = float(r["v_max"] if limits else _design_limit(r, "v_max",
                                                               homotopy_metrics["v_peak"][i]))
        a_max = float(r["a_max"] if limits else _design_limit(r, "a_max",
                                                               homotopy_metrics["a_peak"][i]))
        if not (np.isfinite(v_max) and np.isfinite(a_max)) or b.status[i] in ("infeasible",):
            out[f"{name}_status"][i] = "skipped: no homotopy trajectory"
            continue
        try:
            via = r["via"]
            has_via = np.isfinite(via)
            if name in ("toppra_path", "optimal_path"):
                if i not in paths:
                    paths[i] = case_path(b, i)
                s, q, dq = paths[i]
                if name == "optimal_path":
                    T = float(optimum.path_optimal_duration(q, v_max, a_max, dq_ds=dq, s=s))
                    out[f"{name}_duration"][i] = T
                    out[f"{name}_status"][i] = "ok"
                    continue
                res = retime.retime_path(s, q, dq, v_max, a_max)
            elif name == "toppra_waypoints":
                times = [0.0, r["t_v"], r["t_s"]] if has_via else [0.0, r["t_s"]]
                pos = [r["q0"], via, r["final"]] if has_via else [r["q0"], r["final"]]
                res = retime.retime_waypoints(times, pos, v_max, a_max)
            else:  # ruckig
                from .baselines import jerk

                j_max = float(r["j_max"] if limits else _design_limit(
                    r, "j_max", homotopy_metrics["j_peak"][i]))
                j_max = np.inf if np.isnan(j_max) else j_max
                res = jerk.ruckig_best_via(r["q0"], via if has_via else r["final"], r["final"],
                                           v_max, a_max, j_max)
                if has_via:
                    extra.setdefault("ruckig_via_velocity", np.full(N, np.nan))[i] = \
                        res.via_velocity
            out[f"{name}_status"][i] = "ok" if res.status == "ok" else str(res.status)
            if res.status != "ok":
                continue
            out[f"{name}_duration"][i] = res.duration
            if name.startswith("toppra"):
                extra.setdefault(f"{name}_gridpoints", np.full(N, np.nan))[i] = res.gridpoints
            extra.setdefault(f"{name}_solve_time", np.full(N, np.nan))[i] = res.solve_time
            tv = (res.via_time(via) if name.startswith("toppra") else res.via_time) if has_via \
                else np.nan
            m = trajectory_metrics(_profile_function(res), [tv], [res.duration], [r["q0"]], [via],
                                   [r["final"]])
            for k in METRICS:
                mets[k][i] = m[k][0]
            if record:
                t = np.linspace(0.0, res.duration, int(r["samples"]))
                profiles[i] = (t, res.evaluate(t))
        except Exception as err:  # a baseline failure is a status on its row, never fatal
            out[f"{name}_status"][i] = f"error: {type(err).__name__}: {err}".splitlines()[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        out[f"{name}_ratio"] = rows["t_s"].to_numpy(float) / out[f"{name}_duration"]
    out.update(extra)
    if name != "optimal_path":
        out.update(_metric_columns(f"{name}_", mets))
    return out, profiles


def _design_limit(r, key, own_peak):
    """A design study's limit (the hard goal), else the trajectory's own peak."""
    v = float(r.get(f"design_{key}", np.nan))
    return v if np.isfinite(v) else own_peak


def _fault_injection(case_ids) -> None:
    target = os.environ.get(FAULT_ENV)
    if target and target in set(case_ids):
        os.kill(os.getpid(), signal.SIGKILL)


def solve_chunk(cases: pd.DataFrame, baselines: dict | None = None,
                recording: tuple[str, str] | None = None) -> pd.DataFrame:
    """Solve a chunk of cases (rows of :meth:`pipeline.study.Study.cases`).

    Parameters
    ----------
    cases : pandas.DataFrame
        One row per case: ``case_id``, the model inputs, ``method, tol, max_iter, s_v0,
        samples`` and any other columns (kept as they are).
    baselines : dict of str to bool
        Which of :data:`BASELINES` to compute.
    recording : (path, recording_id) or None
        Write the chunk's profiles and traces to this ``.rrd`` file (atomically).

    Returns
    -------
    pandas.DataFrame
        The input columns plus ``status, message, S_v, zeta, zeta_v, r, iterations,
        predicted_iterations, solve_time``, the homotopy's metrics and every requested
        baseline's ``B_duration, B_ratio, B_status`` and ``B_<metric>`` columns.
    """
    _fault_injection(cases["case_id"])
    rows, recs = _solve(cases, baselines, record=recording is not None)
    rows = conform(rows, cases.columns, baselines)
    if recording is not None:
        from . import recording as rec

        rec.write_chunk_recording(recording[0], recording[1], recs)
    return rows


def case_profiles(cases: pd.DataFrame, baselines: dict | None = None):
    """Rows and :class:`pipeline.recording.CaseRecording` (profiles, traces) of some cases.

    For reports and notebooks: the same computation as :func:`solve_chunk`, nothing written.
    ``cases`` needs the input columns of :func:`solve_chunk` (a results table has them).
    """
    return _solve(cases, baselines, record=True)


def _apply_limits(cases: pd.DataFrame) -> pd.DataFrame:
    """Limits-first rows: replace t_s, t_v (and rule-resolved shapes) by the shortest feasible."""
    from .limits import shortest_duration

    lim = _limits_first(cases)
    if not lim.any():
        return cases
    cases = cases.copy()
    sub = cases[lim]
    rules = {k: sub[f"{k}_rule"].to_numpy(object) if f"{k}_rule" in sub else np.full(len(sub), "")
             for k in ("a", "a_v", "n", "n_v")}
    scale, params, status = shortest_duration(
        {k: sub[k].to_numpy(float) for k in INPUTS}, rules, sub["v_max"].to_numpy(float),
        sub["a_max"].to_numpy(float), sub["j_max"].to_numpy(float))
    cases.loc[lim, "t_s_ref"] = sub["t_s"].to_numpy(float)
    cases.loc[lim, "t_v_ref"] = sub["t_v"].to_numpy(float)
    cases.loc[lim, "limits_scale"] = scale
    cases.loc[lim, "limits_status"] = status
    found = np.isfinite(scale)
    idx = cases.index[lim][found]
    for k in INPUTS:
        cases.loc[idx, k] = params[k][found]
    return cases


def _solve(cases, baselines, record):
    baselines = {k: bool(v) for k, v in (baselines or {}).items() if v}
    cases, failed = expand_designs(cases.reset_index(drop=True))
    cases = _apply_limits(cases)
    parts = [(_error_rows(failed, None), [])] if len(failed) else []
    for _, group in cases.groupby(["method", "tol", "max_iter"], sort=False):
        parts.append(_solve_group(group.reset_index(drop=True), baselines, record))
    rows = pd.concat([p[0] for p in parts], ignore_index=True)
    recs = {r.case_id: r for p in parts for r in p[1]}
    order = {cid: k for k, cid in enumerate(pd.concat([failed["case_id"], cases["case_id"]]))}
    rows = rows.sort_values("case_id", key=lambda s: s.map(order), kind="stable")
    rows = rows.reset_index(drop=True)
    return rows, [recs[c] for c in rows["case_id"] if c in recs]


def _solve_group(group: pd.DataFrame, baselines: dict, record: bool):
    N = len(group)
    try:
        b, seconds = _homotopy(group)
    except Exception as err:
        if N == 1:
            return _error_rows(group, f"{type(err).__name__}: {err}".splitlines()[0]), []
        # isolate the failing cases: solve one by one
        parts = [_solve_group(group.iloc[[k]].reset_index(drop=True), baselines, record)
                 for k in range(N)]
        return (pd.concat([p[0] for p in parts], ignore_index=True),
                [r for p in parts for r in p[1]])
    p = b.inputs
    ok = b.status != "infeasible"
    m = _nan_metrics(N)
    if ok.any():
        sub = b.subset(ok)
        mm = trajectory_metrics(sub.profiles, p["t_v"][ok], p["t_s"][ok], p["q0"][ok],
                                p["via"][ok], p["final"][ok])
        for k in METRICS:
            m[k][ok] = mm[k]
    cols = dict(
        status=b.status.astype(object),
        message=np.where(b.status == "infeasible",
                         "r = 1 and via != final: no trajectory through the via point", ""),
        S_v=b.S_v, zeta=b.zeta, zeta_v=b.zeta_v, r=b.r, iterations=b.iterations,
        predicted_iterations=b.predicted, solve_time=np.full(N, seconds / N),
    )
    cols.update(m)
    profiles = {}
    if record:
        t = _sample_times(p["t_v"], p["t_s"], int(group["samples"].iloc[0]))
        profiles["homotopy"] = (t, b.profiles(t))
    if "williams" in baselines:
        cols.update(_williams(group, p, profiles, record))
    per_case_profiles, paths = {}, {}
    for name in ("toppra_path", "toppra_waypoints", "optimal_path", "ruckig"):
        if name in baselines:
            c, prof = _per_case_baseline(name, group, m, b, record, paths)
            cols.update(c)
            per_case_profiles[name] = prof
    rows = pd.concat([group, pd.DataFrame(cols)], axis=1)
    recs = _recordings(group, rows, b, profiles, per_case_profiles) if record else []
    return rows, recs


def _williams(group, p, profiles, record):
    """Williams' polynomial with the case's waypoints and times; in limits-first mode stretched
    to its own shortest feasible duration under the same limits (closed form)."""
    from .limits import williams_shortest_duration

    N = len(group)
    via = ~np.isnan(p["via"])
    T = p["t_s"].copy()
    lim = _limits_first(group) & via
    if lim.any():
        g = group[lim]
        T[lim] = williams_shortest_duration(p["q0"][lim], p["via"][lim], p["final"][lim],
                                            p["t_v"][lim], p["t_s"][lim], g["v_max"], g["a_max"],
                                            g["j_max"])
    t_v = p["t_v"] * T / p["t_s"]
    with np.errstate(invalid="ignore", divide="ignore"):
        cols = {"williams_duration": np.where(via, T, np.nan),
                "williams_ratio": np.where(via, p["t_s"] / T, np.nan),
                "williams_status": np.where(via, "ok", "n/a: point to point").astype(object)}
    m = _nan_metrics(N)
    if via.any():
        c = williams_coefficients(p["q0"][via], p["via"][via], p["final"][via], t_v[via], T[via])
        mm = trajectory_metrics(lambda t, side: polynomial_profile(c, t), t_v[via], T[via],
                                p["q0"][via], p["via"][via], p["final"][via])
        for k in METRICS:
            m[k][via] = mm[k]
        if record and "homotopy" in profiles:
            t = profiles["homotopy"][0] * (T / p["t_s"])[:, None]
            Y = np.full((4,) + t.shape, np.nan)
            Y[:, via] = polynomial_profile(c, t[via])
            profiles["williams"] = (t, Y)
    cols.update(_metric_columns("williams_", m))
    return cols


def _recordings(group, rows, b, profiles, per_case):
    from .recording import CaseRecording

    info_cols = ["label", *INPUTS, "method", "status", "S_v", "zeta", "zeta_v", "r",
                 "iterations", "overshoot", "v_peak", "a_peak", "j_peak", "continuity"]
    out = []
    for i in range(len(group)):
        info = {k: rows[k].iloc[i] for k in info_cols if k in rows}
        prof = {name: (t[i], Y[:, i]) for name, (t, Y) in profiles.items()
                if np.all(np.isfinite(Y[:, i]))}  # an infeasible case has no profile
        for name, profs in per_case.items():
            if profs[i] is not None:
                prof[name] = profs[i]
        out.append(CaseRecording(case_id=str(group["case_id"].iloc[i]), info=info,
                                 profiles=prof, trace=b.traces[i]))
    return out


def _error_rows(group, message):
    """Rows with status ``"error"``; ``message`` None keeps each row's own ``message``."""
    N = len(group)
    group = group.reset_index(drop=True)
    if message is None:
        message = group.pop("message").to_numpy(object)
    cols = dict(status=np.full(N, "error", object), message=np.full(N, message, object))
    for k in ("S_v", "zeta", "zeta_v", "r", "iterations", "predicted_iterations", "solve_time"):
        cols[k] = np.full(N, np.nan)
    cols.update(_nan_metrics(N))
    return pd.concat([group, pd.DataFrame(cols)], axis=1)


# ---------------------------------------------------------------- design studies


def _shared_goals(row) -> dict:
    """Continuity, rest, overshoot and objective of a design study's case (``design_*``)."""
    return {"continuity": row["design_continuity"], "rest": row["design_rest"],
            "no_overshoot": bool(row["design_no_overshoot"]), "minimize": row["design_minimize"]}


def _goals_of(row):
    """The :class:`pipeline.design.Goals` of a design study's case (its ``design_*`` columns)."""
    from .design import Goals

    lim = {k: float(row[f"design_{k}"]) for k in ("v_max", "a_max", "j_max")}
    return Goals(**_shared_goals(row),
                 pareto=tuple(p for p in str(row["design_pareto"]).split(",") if p),
                 **{k: np.inf if np.isnan(v) else v for k, v in lim.items()})


def _search_options(row) -> dict:
    return {"seed": int(row["design_seed"]), "population": int(row["design_population"]),
            "generations": int(row["design_generations"])}


_RULE_OF = {"continuity": {"C1": {"a_v": "c1"}, "C2": {"n_v": "c2", "a_v": "c2"}},
            "rest": {"v": {"a": "rest"}, "va": {"n": "rest2", "a": "rest2"}}}


def _designed_row(row, case_id, role, params, d, index=None, **extra) -> dict:
    """One output row of a design: the problem's columns with the designed inputs."""
    out = dict(row)
    out.update({k: float(params[k]) for k in INPUTS if k in params})
    for k in ("n", "a", "n_v", "a_v"):
        out[f"{k}_rule"] = ""
    for key, level in (("continuity", d.goals.continuity), ("rest", d.goals.rest)):
        for k, rule in _RULE_OF[key].get(level, {}).items():
            out[f"{k}_rule"] = rule
    objective = ",".join(d.goals.objectives)
    out.update(case_id=case_id, problem_id=row["case_id"], role=role, front_index=index,
               design_status=d.status, design_message=d.message, design_objective=objective,
               design_value=d.values.get(d.goals.objectives[0], np.nan),
               design_evaluations=d.evaluations, design_seconds=d.seconds, **extra)
    return out


def _problem_rows(row) -> list[dict]:
    """Reference (the shapes given, if any), best design and front of one design problem."""
    from .design import design

    goals = _goals_of(row)
    d = design({k: row[k] for k in ("q0", "via", "final", "t_v", "t_s")}, goals,
               front_size=int(row["design_front_size"]), **_search_options(row))
    cid = row["case_id"]
    rows = []
    if all(np.isfinite(float(row[k])) for k in ("n", "a", "n_v", "a_v")):
        ref = dict(row)
        ref.update(problem_id=cid, role="reference", case_id=f"{cid}-ref",
                   design_objective=",".join(goals.objectives))
        rows.append(ref)
    rows.append(_designed_row(row, f"{cid}-design", "design", d.best, d))
    if d.front is not None:
        for k, params in enumerate(d.front.to_dict("records")):
            r = _designed_row(row, f"{cid}-f{k:03d}", "front", params, d, index=k)
            r["design_value"] = params[goals.objectives[0]]
            rows.append(r)
    return rows


def _motion_rows(row) -> list[dict]:
    """One row per joint of a robot study's motion (:func:`pipeline.motion.design_motion`)."""
    import json

    from .motion import design_motion
    from .robots import load_robot

    robot = load_robot(row["robot"])
    joints = json.loads(row["joints"])
    goals = _shared_goals(row)  # the limits: the robot's, per joint
    m = design_motion(joints, float(row["t_v"]), float(row["t_s"]), robot, **goals,
                      **_search_options(row))
    tp = m.toppra
    motion = {"slowest_joint": robot.joint_names[m.slowest] if m.slowest is not None else "",
              "robot_toppra_duration": tp.duration, "robot_toppra_status": tp.status,
              "robot_toppra_ratio": m.t_s / tp.duration if tp.status == "ok" else np.nan,
              "robot_lower_bound": m.lower_bound}
    rows = []
    for j, d in enumerate(m.joints):
        r = _designed_row(row, f"{row['case_id']}-j{j}", "design", d.best, d, joint=j,
                          joint_name=robot.joint_names[j], joint_v_max=robot.v_max[j],
                          joint_a_max=robot.a_max[j], joint_j_max=robot.j_max[j], **motion)
        r["label"] = robot.joint_names[j]
        r["design_objective"] = goals["minimize"]  # the motion's (others: j_peak at its t_s)
        if m.status != "optimal" and d.status == "optimal":
            r["design_status"], r["design_message"] = "infeasible", m.message
        rows.append(r)
    return rows


def expand_designs(cases: pd.DataFrame):
    """Replace each case of a design study by its designed rows; ``(rows, failed)``.

    ``failed`` holds the problems whose design raised, with the message (they are not solved).
    Cases of other studies are returned unchanged.
    """
    if "design_continuity" not in cases:
        return cases, cases.iloc[:0]
    rows, failed = [], []
    for _, row in cases.iterrows():
        try:
            rows += _motion_rows(row) if row.get("robot", "") else _problem_rows(row)
        except Exception as err:  # a failed design is a row with its message, never fatal
            bad = dict(row)
            bad.update(problem_id=row["case_id"], role="design", design_status="error",
                       message=f"design: {type(err).__name__}: {err}".splitlines()[0])
            failed.append(bad)
    return (pd.DataFrame(rows, columns=None if rows else cases.columns),
            pd.DataFrame(failed, columns=None if failed else cases.columns))
