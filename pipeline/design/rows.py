"""The rows a design study or a robot study adds to the results table.

Each case of a design study is a problem: it becomes its reference row (the shapes given, if
any), its best design and the points of its front, sharing ``problem_id``.  A study of ``k`` via
points (``[via_points]``) holds its via inputs in flat columns (``via_0 .. a_v_<k-1>``): the
problem takes them as lists and its rows get the designed shapes there, rules per term.  A robot study's
case is a motion: one row per joint (:func:`pipeline.design.motion.design_motion`).  The rows are
then solved like any other case.  A design's ``time_unit`` (the case's, or with ``[design]
time_unit = "scale"`` the scale found) is its rows' ``time_unit`` column, so the rows are solved,
measured and recorded in seconds (docs/model.md "15.1 Designs at any time scale").
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from ..core.domain import INPUTS, SHAPES, VIA_INPUTS, WAYPOINTS
from ..errors import UsageError, one_line
from ..robot.dynamics import JOINT_KEYS, SUMMARY_KEYS, arm_model
from ..robot.kinematics import link_points
from ..robot.meshes import arm_meshes, mesh_poses
from ..robot.robots import load_robot
from ..robot.simulation import TRACK_JOINT_KEYS, TRACK_KEYS
from .goals import Goals
from .motion import DYNAMICS_METHODS, design_motion
from .scale import SCALE
from .search import design
from .vias import column, gather, row_count

__all__ = ["DESIGN_RESULTS", "DYNAMICS_RESULTS", "TRACKING_RESULTS", "ROBOT_RESULTS", "JOINT_SERIES",
           "expand_designs"]

#: Columns of design studies: each problem (a study case) becomes its reference row (the
#: shapes given, if any), its best design and the points of its front, sharing ``problem_id``.
DESIGN_RESULTS = ("problem_id", "role", "front_index", "design_status", "design_message",
                  "design_objective", "design_value", "design_evaluations", "design_seconds")
#: Column prefix of each trajectory's torque columns (the homotopy's: none).
_PREFIX = {name: "" if name == "homotopy" else f"{name}_" for name in DYNAMICS_METHODS}
#: Torque columns (:func:`pipeline.robot.dynamics.torque_summary`): per motion ``robot_<p><key>``,
#: per joint (its own row) ``joint_<p><key>``, for each trajectory's prefix ``<p>``.
DYNAMICS_RESULTS = tuple([f"robot_{p}{k}" for p in _PREFIX.values() for k in SUMMARY_KEYS]
                         + [f"joint_{p}{k}" for p in _PREFIX.values() for k in JOINT_KEYS])
#: Tracking columns (:func:`pipeline.robot.simulation.track`), per motion ``robot_<p><key>`` and per
#: joint ``joint_<p><key>``, for each trajectory's prefix ``<p>``.
TRACKING_RESULTS = tuple([f"robot_{p}{k}" for p in _PREFIX.values() for k in TRACK_KEYS]
                         + [f"joint_{p}{k}" for p in _PREFIX.values() for k in TRACK_JOINT_KEYS])
#: Columns of robot studies (one row per joint; the motion's columns repeated on each).
ROBOT_RESULTS = ("joint", "joint_name", "joint_v_max", "joint_a_max", "joint_j_max",
                 "slowest_joint", "robot_toppra_duration", "robot_toppra_ratio",
                 "robot_toppra_status", "robot_lower_bound", "robot_ruckig_duration",
                 "robot_ruckig_ratio", "robot_ruckig_status", "joint_tau_max", "joint_tau_rate_max",
                 "robot_toppra_torque_duration", "robot_toppra_torque_ratio",
                 "robot_toppra_torque_status", "robot_dynamics_status", "robot_dynamics_seconds",
                 *DYNAMICS_RESULTS, "joint_kp", "joint_kd", "robot_tracking_status",
                 "robot_tracking_seconds", *TRACKING_RESULTS)
#: A robot study's joint rows carry this column until they are recorded: the joint's series,
#: ``{"torque": {method: (t, tau_j)}, "tracking_error": {method: (t, e_j)}, "profile": {method:
#: (t, P_j)}}`` (the motion's arrays, not copies; ``P_j`` (4, m) the joint's profiles of a
#: multi-joint motion). It is not a results column (the shards leave it out).
JOINT_SERIES = "joint_series"


def _shared_goals(row) -> dict:
    """Continuity, rest, overshoot and objective of a design study's case (``design_*``)."""
    return {"continuity": row["design_continuity"], "rest": row["design_rest"],
            "no_overshoot": bool(row["design_no_overshoot"]), "minimize": row["design_minimize"]}


def _goals_of(row) -> Goals:
    """The :class:`pipeline.design.Goals` of a design study's case (its ``design_*`` columns)."""
    lim = {k: float(row[f"design_{k}"]) for k in ("v_max", "a_max", "j_max")}
    return Goals(**_shared_goals(row),
                 pareto=tuple(p for p in str(row["design_pareto"]).split(",") if p),
                 **{k: np.inf if np.isnan(v) else v for k, v in lim.items()})


def _search_options(row) -> dict:
    return {"seed": int(row["design_seed"]), "population": int(row["design_population"]),
            "generations": int(row["design_generations"])}


#: The ``*_rule`` column each continuity / rest level sets (as a case of a study would state it).
_RULE_OF = {"continuity": {"C1": {"a_v": "c1"}, "C2": {"n_v": "c2", "a_v": "c2"}},
            "rest": {"v": {"a": "rest"}, "va": {"n": "rest2", "a": "rest2"}}}


def _time_unit(row):
    """A case's design time unit: ``"scale"`` (``[design] time_unit``), its ``time_unit`` input
    where it is not 1, else None (the article's seconds, the code path before the unit)."""
    if row.get("design_time_unit", "none") == SCALE:
        return SCALE
    u = float(row.get("time_unit", 1.0))
    return None if u == 1.0 else u


def _problem(row) -> dict:
    """The waypoints and times of a design study's case: the via inputs as lists of ``k`` for a
    study with ``[via_points]``; its ``time_unit`` (:func:`_time_unit`) where there is one."""
    k = row_count(row)
    unit = _time_unit(row)
    out = {key: row[key] for key in WAYPOINTS} if not k else {
        key: [float(row[column(key, j)]) for j in range(k)] if key in VIA_INPUTS else row[key]
        for key in WAYPOINTS}
    return out if unit is None else {**out, "time_unit": unit}


def _shapes_given(row) -> bool:
    """Whether a case gives every shape (its reference design)."""
    k = row_count(row)
    keys = [key for key in SHAPES if not k or key not in VIA_INPUTS]
    keys += [column(key, j) for key in ("n_v", "a_v") for j in range(k)]
    return all(np.isfinite(float(row[key])) for key in keys)


def _rules(d, k: int) -> dict:
    """The ``*_rule`` columns of a design's levels; with ``k`` via points in flat columns (a
    study with ``[via_points]``) the via terms' rules joined by ",", as a case states them."""
    out = dict.fromkeys((f"{key}_rule" for key in SHAPES), "")
    for key, rule in _RULE_OF["rest"].get(d.goals.rest, {}).items():
        out[f"{key}_rule"] = rule
    classes = d.goals.continuity
    if not k:
        for key, rule in _RULE_OF["continuity"].get(classes, {}).items():
            out[f"{key}_rule"] = rule
        return out
    classes = classes if isinstance(classes, tuple) else (classes,) * k
    for key in ("n_v", "a_v"):
        per = [_RULE_OF["continuity"].get(c, {}).get(key, "") for c in classes]
        out[f"{key}_rule"] = ",".join(per) if any(per) else ""
    return out


def _designed_row(row, case_id, role, params, d, index=None, **extra) -> dict:
    """One output row of a design: the problem's columns with the designed inputs (in the flat
    via columns for a study of ``k`` via points)."""
    out = dict(row)
    k = row_count(row)
    for key in INPUTS:
        if key not in params:
            continue
        if k and key in VIA_INPUTS:
            values = np.atleast_1d(np.asarray(params[key], float))
            out.update({column(key, j): float(values[j]) for j in range(k)})
        else:
            out[key] = float(params[key])
    if "time_unit" in params:  # the design's unit: its rows are solved in seconds with it
        out["time_unit"] = float(params["time_unit"])
    out.update(_rules(d, k))
    objective = ",".join(d.goals.objectives)
    out.update(case_id=case_id, problem_id=row["case_id"], role=role, front_index=index,
               design_status=d.status, design_message=d.message, design_objective=objective,
               design_value=d.values.get(d.goals.objectives[0], np.nan),
               design_evaluations=d.evaluations, design_seconds=d.seconds, **extra)
    return out


def _problem_rows(row) -> list[dict]:
    """Reference (the shapes given, if any), best design and front of one design problem."""
    goals = _goals_of(row)
    d = design(_problem(row), goals, front_size=int(row["design_front_size"]),
               **_search_options(row))
    cid = row["case_id"]
    rows = []
    if _shapes_given(row):
        ref = dict(row)
        ref.update(problem_id=cid, role="reference", case_id=f"{cid}-ref",
                   design_objective=",".join(goals.objectives))
        rows.append(ref)
    rows.append(_designed_row(row, f"{cid}-design", "design", d.best, d))
    if d.front is not None:
        k = row_count(row)
        for i, params in enumerate(d.front.to_dict("records")):
            r = _designed_row(row, f"{cid}-f{i:03d}", "front", gather(params, k), d, index=i)
            r["design_value"] = params[goals.objectives[0]]
            rows.append(r)
    return rows


def _torque_columns(m, robot) -> dict:
    """The motion's torque and tracking columns (nan where a trajectory has none) and the
    torque-limited T*."""
    tt = m.toppra_torque
    out = {"robot_dynamics_status": m.dynamics_status, "robot_dynamics_seconds": m.dynamics_seconds,
           "robot_toppra_torque_status": tt.status if tt is not None else "",
           "robot_toppra_torque_duration": tt.duration if tt is not None else np.nan,
           "robot_toppra_torque_ratio": m.t_s / tt.duration if tt is not None and tt.ok else np.nan}
    out.update(robot_tracking_status=m.tracking_status, robot_tracking_seconds=m.tracking_seconds)
    for name, p in _PREFIX.items():
        summary, run = m.dynamics.get(name), m.tracking.get(name)
        out.update({f"robot_{p}{k}": summary.motion[k] if summary else np.nan for k in SUMMARY_KEYS})
        out.update({f"robot_{p}{k}": run.motion[k] if run else np.nan for k in TRACK_KEYS})
    return out


def _joint_torque_columns(m, robot, j) -> dict:
    """Joint ``j``'s torque columns and limits (nan without a dynamic model)."""
    out = {"joint_tau_max": robot.tau_max[j] if robot.has_dynamics else np.nan,
           "joint_tau_rate_max": robot.tau_rate_max[j] if robot.has_dynamics else np.nan}
    out.update(joint_kp=robot.kp[j] if robot.has_control else np.nan,
               joint_kd=robot.kd[j] if robot.has_control else np.nan)
    for name, p in _PREFIX.items():
        summary, run = m.dynamics.get(name), m.tracking.get(name)
        out.update({f"joint_{p}{k}": summary.joints[k][j] if summary else np.nan for k in JOINT_KEYS})
        out.update({f"joint_{p}{k}": run.joints[k][j] if run else np.nan for k in TRACK_JOINT_KEYS})
    return out


#: Samples of each trajectory's arm in 3D when the study gives none.
_ARM_SAMPLES = 201
#: Samples of the motion's toppra retiming in a joint's series (thinned when recorded).
_PROFILE_SAMPLES = 1001


def _motion_profiles(m) -> dict:
    """The multi-joint motions' profiles that a joint's own baselines do not give: toppra's
    retiming of the joint path, ``{"toppra": (t, P)}`` with ``P`` (4, dof, m) at ``m`` uniform
    times over its duration (none when toppra failed)."""
    tp = m.toppra
    if tp is None or not tp.ok:
        return {}
    t = np.linspace(0.0, float(tp.toppra_duration), _PROFILE_SAMPLES)
    return {"toppra": (t, tp.evaluate(t, 3))}


def _arm(m, robot, samples: int) -> dict | None:
    """The motion's arm in 3D (:attr:`pipeline.recording.CaseRecording.arm`): each trajectory
    with a trusted motion at ``samples`` uniform times over its duration as the chain of points
    of :func:`pipeline.robot.kinematics.link_points` and, where the URDF has collision meshes
    (:func:`pipeline.robot.meshes.arm_meshes`), the meshes and their poses at those times; the
    end effector at the via poses; None without a dynamic model (no URDF)."""
    if not robot.has_dynamics:
        return None
    arm = arm_model(robot.urdf, robot.joint_names)
    meshes = arm_meshes(robot.urdf, robot.joint_names)
    links, poses = {}, {}
    for name in DYNAMICS_METHODS:
        try:
            duration, f = m.reference(name)
        except UsageError:  # not computed, or no trusted trajectory: no arm
            continue
        t = np.linspace(0.0, duration, samples)
        Q = f(t, order=0)[0]
        links[name] = (t, link_points(arm, Q))
        if meshes is not None:
            poses[name] = mesh_poses(meshes, Q)
    vias = np.asarray(m.waypoints["via"], float).reshape(-1, len(robot.joint_names)).T
    out = {"links": links, "via": link_points(arm, vias)[:, -1]}
    if meshes is not None:
        out["meshes"] = list(zip(meshes.names, meshes.contents, meshes.media_types, meshes.scales,
                                 strict=True))
        out["poses"] = poses
    return out


def _joint_series(m, j, profiles) -> dict:
    """Joint ``j``'s torque and tracking-error series of every trajectory of the motion, and its
    profiles of the motions of :func:`_motion_profiles` (``profiles``)."""
    out = {"torque": {name: (m.torque_times[name], summary.tau[j])
                      for name, summary in m.dynamics.items()},
           "tracking_error": {name: (run.t, run.error[j]) for name, run in m.tracking.items()},
           "profile": {name: (t, P[:, j]) for name, (t, P) in profiles.items()}}
    return {k: v for k, v in out.items() if v}


def _motion_rows(row) -> list[dict]:
    """One row per joint of a robot study's motion (:func:`pipeline.design.motion.design_motion`);
    ``joints["via"]`` is one pose, or a list of ``k`` poses with ``[via_points] t_v``."""
    robot = load_robot(row["robot"])
    joints = json.loads(row["joints"])
    goals = _shared_goals(row)  # the limits: the robot's, per joint
    t_v = _problem(row)["t_v"]  # k via poses: their times, in the flat columns t_v_0 ..
    m = design_motion(joints, t_v if row_count(row) else float(t_v), float(row["t_s"]), robot, **goals,
                      tau_max=str(row.get("design_tau_max", "none")), time_unit=_time_unit(row),
                      **_search_options(row))
    tp = m.toppra
    motion = {"slowest_joint": robot.joint_names[m.slowest] if m.slowest is not None else "",
              "robot_toppra_duration": tp.duration, "robot_toppra_status": tp.status,
              "robot_toppra_ratio": m.t_s / tp.duration if tp.ok else np.nan,
              "robot_lower_bound": m.lower_bound, "robot_ruckig_duration": m.ruckig.duration,
              "robot_ruckig_status": m.ruckig.status,
              "robot_ruckig_ratio": m.t_s / m.ruckig.duration if m.ruckig.ok else np.nan,
              **_torque_columns(m, robot)}
    rows, profiles = [], _motion_profiles(m)
    for j, d in enumerate(m.joints):
        r = _designed_row(row, f"{row['case_id']}-j{j}", "design", d.best, d, joint=j,
                          joint_name=robot.joint_names[j], joint_v_max=robot.v_max[j],
                          joint_a_max=robot.a_max[j], joint_j_max=robot.j_max[j], **motion,
                          **_joint_torque_columns(m, robot, j))
        r[JOINT_SERIES] = _joint_series(m, j, profiles)
        if j == 0:
            r[JOINT_SERIES]["arm"] = _arm(m, robot, int(row.get("samples", _ARM_SAMPLES)))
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
                       message=f"design: {one_line(err)}")
            failed.append(bad)
    return (pd.DataFrame(rows, columns=None if rows else cases.columns),
            pd.DataFrame(failed, columns=None if failed else cases.columns))
