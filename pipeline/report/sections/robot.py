"""Robot runs: per motion, each joint's design against its limits and the multi-DOF toppra."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure

from ...baselines import retime_joint_path
from ...core.domain import INPUTS
from ...core.paths import joint_path
from ...design.motion import DYNAMICS_METHODS
from ...errors import RecordingError
from ...recording.entities import SIGNAL_UNITS
from ...recording.read import read_batches
from ...verdicts import angle_unit
from ..blocks import Figure, Section, Table, Text, cells, fmt
from ..plots import joint_grid, layered, legend_cell, png, series_rgb
from ..run import Run
from .designs import goal_text

#: A joint's peak over its limit at or above this is the limit reached (the design's search
#: stops within its tolerance of a hard goal).
ACTIVE = 0.999
#: The C1 and rest rules need every t_v > 1 and t_s > 1 in the model's time unit: a shortest
#: motion this close to 1 there was stopped by the rule.
RULE_MARGIN = 1.02
#: The limits a joint's design is held to: (peak column, limit column, how it reads).
LIMITS = (("v_peak", "joint_v_max", "|v|"), ("a_peak", "joint_a_max", "|a|"),
          ("j_peak", "joint_j_max", "|j|"))


def _ratios(g: pd.DataFrame) -> pd.DataFrame:
    """Each joint's peak over its limit, a column per limit (``"|v|"``, ...)."""
    return pd.DataFrame({name: (g[peak] / g[lim]).to_numpy(float) for peak, lim, name in LIMITS},
                        index=g["joint_name"].astype(str))


def what_set_t_s(g: pd.DataFrame) -> str:
    """What set a motion's t_s: given; the joints' limits that it reaches (with their ratios);
    the rule t_v > 1 (or t_s > 1) in the model's time unit where the motion is at it (with the
    highest ratio when no limit is reached)."""
    first = g.iloc[0]
    if str(first.get("design_minimize", "")) != "t_s":
        return "t_s as given"
    ratios = _ratios(g)
    active = [f"{j}'s {name} limit ({name}/{name[1]}_max = {fmt(r)})"
              for j, row in ratios.iterrows() for name, r in row.items() if r >= ACTIVE]
    unit = float(first["time_unit"]) if "time_unit" in g else 1.0
    via_times = [float(first[c]) for c in g.columns if re.fullmatch(r"t_v(_\d+)?", c)
                 and np.isfinite(float(first[c]))]
    rule = next(((what, min(times) / unit) for what, times in
                 (("t_v", via_times), ("t_s", [float(first["t_s"])]))
                 if times and min(times) / unit <= RULE_MARGIN), None)
    if active:
        return "t_s set by " + ", ".join(active) + (
            f", at {rule[0]} = {fmt(rule[1])} in the model's time unit (the rule: "
            f"{rule[0]} > 1)" if rule else "")
    stacked = ratios.stack()
    highest = ""
    if stacked.notna().any():
        joint, name = stacked.idxmax()
        highest = f"; no joint limit reached (highest: {joint}'s {name}/{name[1]}_max = " \
                  f"{fmt(stacked.max())})"
    if rule:
        return (f"t_s set by the rule {rule[0]} > 1 in the model's time unit ({rule[0]} = "
                f"{fmt(rule[1])} units of {fmt(unit)} s){highest}")
    return "t_s the shortest the search found" + highest


def _motion_figure(g: pd.DataFrame) -> MplFigure | None:
    """Joint positions and |v| / v_max of one motion: the design and toppra on the same path."""
    if not g["status"].eq("exact").all():
        return None
    first = g.iloc[0]
    t_s = float(first["t_s"])
    v_max, a_max = g["joint_v_max"].to_numpy(float), g["joint_a_max"].to_numpy(float)
    unit = float(first["time_unit"]) if "time_unit" in g else 1.0  # the design's model time
    s, Q, dQ = joint_path(g[list(INPUTS)].to_dict("records"), float(first["t_v"]), t_s,
                          time_unit=None if unit == 1.0 else unit)
    t, Y = s * t_s, np.stack([Q, dQ / t_s])  # the path is the design itself, s = t / t_s
    tp = retime_joint_path(s, Q, dQ, v_max, a_max)
    if tp.ok:
        tt = np.linspace(0.0, tp.duration, 400)
        Z = tp.evaluate(tt, order=1)
    fig = MplFigure(figsize=(11, 3.6))
    ax_q, ax_v = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for j in range(len(g)):
        color = f"C{j % 10}"
        name = str(g["joint_name"].iloc[j])
        ax_q.plot(t, Y[0, j], color=color, label=name)
        ax_v.plot(t, np.abs(Y[1, j]) / v_max[j], color=color)
        if tp.ok:
            ax_q.plot(tt, Z[0, j], color=color, ls="--", lw=0.9)
            ax_v.plot(tt, np.abs(Z[1, j]) / v_max[j], color=color, ls="--", lw=0.9)
    ax_q.set_xlabel("t (s)")
    ax_q.set_ylabel(f"position ({angle_unit(g)})")
    ax_v.set_xlabel("t (s)")
    ax_v.set_ylabel("|v| / v_max (1: the joint's limit)")
    ax_v.axhline(1.0, color="black", lw=0.8)
    ax_q.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


#: The torque table's rows: each trajectory's title and its column prefix (design/rows.py).
_TORQUE_ROWS = (("IOSTV-HF design", ""), ("Williams, same t_v, t_s", "williams_"),
                ("toppra (|v|, |a|)", "toppra_"), ("toppra (|v|, |a|, |tau|)", "toppra_torque_"),
                ("ruckig (|v|, |a|, |j|)", "ruckig_"))


_TITLES = dict(zip(DYNAMICS_METHODS, (title for title, _ in _TORQUE_ROWS), strict=True))


def _signals(run: Run, g: pd.DataFrame) -> dict:
    """The motion's recorded signals: ``{quantity: {method: (t (m,), Y (dof, m))}}``, joints in
    the rows' order (empty without recordings or signals)."""
    if not run.recordings:
        return {}
    ids = list(g["case_id"].astype(str))
    try:
        batches, _ = read_batches(run.recordings, ids)
    except RecordingError:
        return {}
    found: dict = {}  # a joint's series may be a batch of its own (a view per joint)
    for b in batches:
        if b.quantity in SIGNAL_UNITS and b.method in DYNAMICS_METHODS:
            for j, c in enumerate(b.case_ids):
                found.setdefault((b.quantity, b.method), {})[c] = (b.index, b.values[:, j])
    out: dict = {}
    for (quantity, method), series in found.items():
        if not all(c in series and np.array_equal(series[c][0], series[ids[0]][0]) for c in ids):
            continue  # not every joint of the motion, or not at the same times
        out.setdefault(quantity, {})[method] = (series[ids[0]][0] * 1e-9,
                                                np.stack([series[c][1] for c in ids]))
    return out


def _signal_figure(g: pd.DataFrame, series: dict, quantity: str, title: str) -> MplFigure:
    """One subplot per joint: each trajectory's signal in its colour (torques: ±tau_max dashed)."""
    names = list(g["joint_name"].astype(str))
    fig, axs = joint_grid(len(names), title)
    unit = SIGNAL_UNITS[quantity]
    drawn = [m for m in DYNAMICS_METHODS if m in series]
    for method, style in layered(drawn).items():  # coinciding lines each stay visible
        t, Y = series[method]
        for ax, y in zip(axs[:len(names)], Y, strict=False):
            ax.plot(t, y, color=series_rgb(method), label=_TITLES[method], **style)
    for j, ax in enumerate(axs[:len(names)]):
        if quantity == "torque":
            tau_max = float(g["joint_tau_max"].iloc[j])
            for sign in (1, -1):
                ax.axhline(sign * tau_max, color="black", ls="--", lw=0.8,
                           label="±tau_max" if sign == 1 else None)
        ax.set_title(names[j], fontsize=10)
        ax.set_ylabel(f"{quantity.replace('_', ' ')} ({unit})")
    legend_cell(fig, axs, len(names))
    return fig


def _signal_figures(run: Run, pid: str, g: pd.DataFrame) -> list:
    """The motion's torque and tracking-error figures, from the run's recordings."""
    series = _signals(run, g)
    out = []
    if "torque" in series:
        out.append(Figure(f"torques-{pid}", png(_signal_figure(
            g, series["torque"], "torque", f"Joint torques of motion {pid}")),
            f"Motion {pid}: joint torques tau_i(t) (Pinocchio RNEA, gravity included) of each "
            "trajectory, one plot per joint, ±tau_max dashed (from the recordings: about "
            "[sampling] samples a trajectory)."))
    if "tracking_error" in series:
        out.append(Figure(f"tracking-{pid}", png(_signal_figure(
            g, series["tracking_error"], "tracking_error", f"Tracking errors of motion {pid}")),
            f"Motion {pid}: tracking error e_i(t) = q_ref,i - q_i of the simulated arm "
            "(computed torque at 1 kHz, the torque held) following each trajectory, at the "
            "control instants, one plot per joint."))
    return out


def _torque_table(first: pd.Series) -> Table | None:
    """Per trajectory of one motion: torques against the limits, rate, jump, RMS, energy."""
    if first.get("robot_dynamics_status", "") != "ok":
        return None
    rows = [{"trajectory": title,
             "max |tau|/tau_max": first[f"robot_{p}tau_peak_ratio"],
             "max |dtau/dt| (N m/s)": first[f"robot_{p}tau_rate_peak"],
             "/ limit": first[f"robot_{p}tau_rate_ratio"],
             "max tau jump (N m)": first[f"robot_{p}tau_jump"],
             "RMS |tau| (N m)": first[f"robot_{p}tau_rms"],
             "energy (J)": first[f"robot_{p}energy"]} for title, p in _TORQUE_ROWS]
    return Table(cells(pd.DataFrame(rows)), "Joint torques (Pinocchio RNEA, gravity included)")


def _tracking_table(g: pd.DataFrame) -> Table | None:
    """Per trajectory of one motion: tracking error of the simulated arm, worst joint and which."""
    first = g.iloc[0]
    if first.get("robot_tracking_status", "") != "ok":
        return None
    names = g["joint_name"].to_numpy()
    rows = []
    for title, p in _TORQUE_ROWS:
        per_joint = g[f"joint_{p}track_max"].to_numpy(float)
        worst = names[int(np.nanargmax(per_joint))] if np.isfinite(per_joint).any() else ""
        rows.append({"trajectory": title, "max |e| (rad)": first[f"robot_{p}track_max"],
                     "worst joint": worst, "RMS e, worst joint (rad)": first[f"robot_{p}track_rms"],
                     "peak |tau_cmd|/tau_max": first[f"robot_{p}tau_sat_peak"]})
    kp, kd = (", ".join(fmt(x) for x in g[k].unique()) for k in ("joint_kp", "joint_kd"))
    return Table(cells(pd.DataFrame(rows)),
                 f"Tracking (computed torque, Kp = {kp} 1/s^2, Kd = {kd} 1/s, 1 kHz, saturated at "
                 f"tau_max; simulated {fmt(first['robot_tracking_seconds'])} s)")


def section(run: Run) -> Section:
    """Robot studies: per motion, each joint's design against its limits; multi-DOF toppra."""
    df = run.df
    blocks: list = [Text(
        "One row per joint. All joints share t_v and t_s; with `minimize = \"t_s\"` the slowest "
        "joint's shortest feasible t_s sets the motion's and the other joints are designed again "
        "there for the lowest peak jerk. The ratios are peak over the joint's limit (hard "
        "goals, ≤ 1). toppra retimes the same joint-space path under the same per-joint |v|, "
        "|a| limits (no jerk limit); the lower bound is the slowest joint's exact 1-DOF optimum "
        "along the path. The C1 and rest rules need t_v > 1 and t_s > 1 in the model's time "
        "unit (the method is not time-unit invariant), which can bound t_s before any joint "
        "limit does unless the time unit scales with the duration (`time_unit = \"scale\"`). "
        "Torques: RNEA "
        "on the robot file's URDF (no friction); a torque jump is where the acceleration jumps "
        "(a C1 via point, toppra's grid points: an unbounded torque rate there, left out of the "
        "rate column; the peaks are refined between the samples, toppra's are its samples'). "
        "Tracking: one computed-torque controller for every trajectory, sampled at 1 kHz, its "
        "torque held over each period, the arm a continuous plant (Pinocchio's ABA, RK4, "
        "converged), the controller's model the plant's: the error, at the control instants, "
        "is the 1 kHz hold's and saturation's; above 1, the peak commanded torque was cut to "
        "tau_max.")]
    for pid, g in df.groupby("problem_id", sort=False):
        first = g.iloc[0]
        t = pd.DataFrame({
            "joint": g["joint_name"], "q0": g["q0"], "via": g["via"], "final": g["final"],
            "n": g["n"], "a": g["a"], "n_v": g["n_v"], "a_v": g["a_v"],
            "|v|/v_max": g["v_peak"] / g["joint_v_max"],
            "|a|/a_max": g["a_peak"] / g["joint_a_max"],
            "|j|/j_max": g["j_peak"] / g["joint_j_max"], "continuity": g["continuity"],
            "status": g["design_status"]})
        summary = (f"**Motion `{pid}`** ({goal_text(first)}): t_v = {fmt(first['t_v'])} s, "
                   f"t_s = {fmt(first['t_s'])} s"
                   + f" ({what_set_t_s(g)})"
                   + (f", time unit {fmt(first['time_unit'])} s"
                      if "time_unit" in g and float(first["time_unit"]) != 1.0 else "")
                   + f"; toppra multi-DOF T* = {fmt(first['robot_toppra_duration'])} s "
                   f"({first['robot_toppra_status']}), t_s / T* = "
                   f"{fmt(first['robot_toppra_ratio'])}; lower bound "
                   f"{fmt(first['robot_lower_bound'])} s; ruckig multi-DOF (|v|, |a|, |j|, its "
                   f"own path through the via pose) T* = {fmt(first['robot_ruckig_duration'])} s "
                   f"({first['robot_ruckig_status']}), t_s / T* = {fmt(first['robot_ruckig_ratio'])}.")
        if first.get("robot_dynamics_status", "") == "ok":
            summary += (f" Under the torque limits too, toppra T* = "
                        f"{fmt(first['robot_toppra_torque_duration'])} s "
                        f"({first['robot_toppra_torque_status']}), t_s / T* = "
                        f"{fmt(first['robot_toppra_torque_ratio'])}.")
        blocks += [Text(summary), Table(cells(t), f"Joint designs of motion {pid}")]
        torques = _torque_table(first)
        if torques is not None:
            blocks.append(torques)
        tracking = _tracking_table(g)
        if tracking is not None:
            blocks.append(tracking)
        if torques is not None:
            figures = _signal_figures(run, str(pid), g)
            blocks += figures or [Text("Torque and tracking-error figures: from the run's "
                                       "recordings (run without `--no-recordings`).")]
        fig = _motion_figure(g)
        if fig is not None:
            blocks.append(Figure(f"motion-{pid}", png(fig),
                                 f"Motion {pid}: each joint's position and |velocity| / v_max, "
                                 "the homotopy design (solid) and toppra's time-optimal "
                                 "retiming of the same path (dashed)."))
        bad = g[g["design_status"] != "optimal"]
        if len(bad):
            blocks.append(Text("Infeasible: " + str(bad["design_message"].iloc[0])))
    return Section("Robot motions", "robot", blocks)
