"""Design goals with dynamics (pipeline.design.motion, tau_max = "robot" and the motion objectives
tau_peak, tau_rate_peak, energy): real per-joint searches, real Pinocchio, the real CLI."""

import re
import tomllib

import numpy as np
import pandas as pd
import pytest

from pipeline.design.goals import TAU_MARGIN
from pipeline.design.motion import design_motion, homotopy_profiles
from pipeline.design.rows import DYNAMICS_RESULTS
from pipeline.errors import DesignError, StudyError
from pipeline.robot.dynamics import arm_model, inverse_dynamics
from pipeline.robot.robots import ROBOTS_DIR, load_robot
from pipeline.study import parse_study
from tests.support.runs import run_cli

PANDA = load_robot("panda")
WAYPOINTS = {"q0": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
             "via": [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2],
             "final": [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]}
FAST = {"continuity": "C1", "rest": "v", "population": 5, "generations": 3}
PANDA_TEXT = (ROBOTS_DIR / "panda.toml").read_text()


def weak_panda(tmp_path, scale):
    """The Panda with its torque limits scaled by ``scale``, as a robot file."""
    lim = [float(scale * x) for x in PANDA.tau_max]
    text = re.sub(r"^tau_max = .*$", f"tau_max = {lim}", PANDA_TEXT, flags=re.M)
    path = tmp_path / f"weak{scale}.toml"
    path.write_text(text.replace('name = "panda"', 'name = "weak"'))
    return load_robot(path)


def kinematic_panda(tmp_path):
    """The Panda without its dynamic model (no urdf, torque limits or gains)."""
    text = PANDA_TEXT.split("# gains of the tracking")[0]
    text = re.sub(r"^(urdf|tau_max|tau_rate_max) = .*$", "", text, flags=re.M)
    path = tmp_path / "kinematic.toml"
    path.write_text(text)
    return path


def dense_peak_ratio(m, robot, samples=5001):
    """Worst |tau_i| / tau_max_i of a designed motion, by RNEA at dense samples."""
    arm = arm_model(robot.urdf, robot.joint_names)
    _, P = homotopy_profiles([d.best for d in m.joints], m.t_v, m.t_s, samples=samples)
    return float(np.max(np.abs(inverse_dynamics(arm, *P[:3])) / robot.tau_max[:, None]))


def test_minimizing_tau_peak_is_never_worse_than_the_default_design():
    default = design_motion(WAYPOINTS, 1.1, 2.2, PANDA, minimize="j_peak", **FAST)
    gentle = design_motion(WAYPOINTS, 1.1, 2.2, PANDA, minimize="tau_peak", **FAST)
    assert gentle.status == default.status == "optimal"
    assert (gentle.t_v, gentle.t_s) == (default.t_v, default.t_s) == (1.1, 2.2)
    assert gentle.candidates > 1
    worst = {k: m.dynamics["homotopy"].motion["tau_peak_ratio"] for k, m in
             (("default", default), ("gentle", gentle))}
    assert worst["gentle"] <= worst["default"]
    # every joint still meets its kinematic goals
    for j, d in enumerate(gentle.joints):
        assert d.values["v_peak"] <= PANDA.v_max[j] * (1 + 1e-6)
        assert d.values["a_peak"] <= PANDA.a_max[j] * (1 + 1e-6)


def test_tau_max_robot_holds_under_low_torque_limits(tmp_path):
    weak = weak_panda(tmp_path, 0.45)
    kinematic = design_motion(WAYPOINTS, 1.1, 2.2, weak, minimize="t_s", **FAST)
    assert dense_peak_ratio(kinematic, weak) > TAU_MARGIN  # the shortest t_s breaks the limits
    m = design_motion(WAYPOINTS, 1.1, 2.2, weak, minimize="t_s", tau_max="robot", **FAST)
    assert m.status == "optimal", m.message
    assert m.t_s > kinematic.t_s and m.t_v / m.t_s == pytest.approx(kinematic.t_v / kinematic.t_s)
    # within the margin at the design's samples, within it to 1e-3 at 5x denser ones
    assert m.dynamics["homotopy"].motion["tau_peak_ratio"] <= TAU_MARGIN
    assert dense_peak_ratio(m, weak) <= TAU_MARGIN * (1 + 1e-3)


def test_gravity_above_the_torque_limits_is_an_infeasible_status(tmp_path):
    weak = weak_panda(tmp_path, 0.2)
    m = design_motion(WAYPOINTS, 1.1, 2.2, weak, minimize="tau_peak", tau_max="robot", **FAST)
    assert m.status == "infeasible"
    assert "tau_max = robot: gravity alone needs" in m.message and "panda_joint2" in m.message


def one_line_error(cls, call):
    with pytest.raises(cls) as err:
        call()
    assert "\n" not in str(err.value)
    return str(err.value)


def test_dynamic_goals_without_a_dynamic_model_are_one_line(tmp_path):
    robot = load_robot(kinematic_panda(tmp_path))
    assert not robot.has_dynamics
    msg = one_line_error(DesignError, lambda: design_motion(WAYPOINTS, 1.1, 2.2, robot,
                                                            minimize="energy", **FAST))
    assert msg.startswith("minimize: 'energy'") and "no dynamic model" in msg
    msg = one_line_error(DesignError, lambda: design_motion(WAYPOINTS, 1.1, 2.2, robot,
                                                            tau_max="robot", **FAST))
    assert msg.startswith("tau_max: 'robot'") and "urdf" in msg
    msg = one_line_error(DesignError, lambda: design_motion(WAYPOINTS, 1.1, 2.2, PANDA,
                                                            tau_max="yes", **FAST))
    assert msg.startswith("tau_max: 'yes': allowed 'none', 'robot'")


DESIGN_STUDY = """
name = "dyn-goal"
[inputs]
q0 = 0.0
via = 0.5
final = 1.0
t_v = 1.5
t_s = 3.0
[design]
minimize = "tau_peak"
"""


def robot_study(robot, minimize):
    return f"""
name = "dyn-goal-panda"
robot = "{robot}"
[inputs]
t_v = 1.5
t_s = 3.0
[joints]
q0 = {WAYPOINTS["q0"]}
via = {WAYPOINTS["via"]}
final = {WAYPOINTS["final"]}
[design]
continuity = "C1"
rest = "v"
minimize = "{minimize}"
population = 5
generations = 3
"""


def test_a_dynamic_objective_outside_a_robot_study_is_one_line(tmp_path):
    msg = one_line_error(StudyError, lambda: parse_study(tomllib.loads(DESIGN_STUDY)))
    assert "design.minimize" in msg and "'tau_peak'" in msg and "robot study" in msg
    msg = one_line_error(StudyError, lambda: parse_study(tomllib.loads(
        robot_study(kinematic_panda(tmp_path), "tau_rate_peak"))))
    assert "design.minimize" in msg and "no dynamic model" in msg
    assert parse_study(tomllib.loads(robot_study("panda", "energy"))).size == 1


@pytest.mark.slow
def test_a_study_minimizing_energy_runs_through_the_cli(tmp_path):
    (tmp_path / "energy.toml").write_text(robot_study("panda", "energy"))
    r = run_cli("run", tmp_path / "energy.toml", "--data", tmp_path / "run", "--no-recordings")
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert len(df) == 7 and df["design_objective"].eq("energy").all()
    assert df["design_status"].eq("optimal").all() and df["robot_dynamics_status"].eq("ok").all()
    assert np.isfinite(df[list(DYNAMICS_RESULTS)].to_numpy(float)).all()
    assert df["robot_energy"].iloc[0] > 0


@pytest.mark.slow
def test_tau_max_is_a_study_axis_that_keeps_a_weak_robot_within_its_torques(tmp_path):
    """``tau_max = ["none", "robot"]`` in a study: the "robot" motions of a Panda with 0.45x its
    torque limits stay within 0.95 of them, and the key at its default changes no case id."""
    weak = weak_panda(tmp_path, 0.45)
    text = robot_study(str(tmp_path / "weak0.45.toml"), "t_s").replace(
        'minimize = "t_s"', 'minimize = "t_s"\ntau_max = ["none", "robot"]')
    (tmp_path / "tau.toml").write_text(text)
    r = run_cli("run", tmp_path / "tau.toml", "--data", tmp_path / "run", "--no-recordings")
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert sorted(df["design_tau_max"].unique()) == ["none", "robot"]
    peak = df.groupby("design_tau_max")["robot_tau_peak_ratio"].max()
    assert np.isfinite(peak["none"]) and peak["robot"] <= TAU_MARGIN * (1 + 1e-3)
    plain = parse_study(tomllib.loads(robot_study("panda", "t_s"))).cases()["case_id"]
    explicit = parse_study(tomllib.loads(robot_study("panda", "t_s").replace(
        'minimize = "t_s"', 'minimize = "t_s"\ntau_max = "none"'))).cases()["case_id"]
    assert list(plain) == list(explicit)
    assert weak.tau_max.max() < PANDA.tau_max.max()
