"""Robot definitions (pipeline.robot.robots) and multi-DOF toppra retiming (real solves, no mocks)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pipeline
from pipeline.baselines import joint_lower_bound, retime_joint_path
from pipeline.baselines.optimum import path_optimal_duration
from pipeline.robot import dynamics, robots
from pipeline.robot.robots import ROBOTS_DIR, Robot, RobotError, available_robots, load_robot

PANDA = dict(
    q_min=[-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    q_max=[2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    v_max=[2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    a_max=[15, 7.5, 10, 12.5, 15, 20, 20],
    j_max=[7500, 3750, 5000, 6250, 7500, 10000, 10000],
)

GOOD = """name = "two"
description = "a test arm"
source = "made up"
units = "rad"

[joints]
names = ["j1", "j2"]
q_min = [-1.0, -2.0]
q_max = [1.0, 2.0]
v_max = [1.0, 2.0]
a_max = [3.0, 4.0]
j_max = [10.0, 20.0]
"""


# ----------------------------------------------------------------------------------------------
# robots.py
# ----------------------------------------------------------------------------------------------


def test_panda_datasheet_values():
    r = load_robot("panda")
    assert isinstance(r, Robot) and r.dof == 7 and len(r.joint_names) == 7
    assert r.units == "rad" and r.source == "https://frankaemika.github.io/docs/control_parameters.html"
    for key, values in PANDA.items():
        assert getattr(r, key).dtype == float and getattr(r, key).tolist() == values, key
    assert "panda" in available_robots()
    assert load_robot(ROBOTS_DIR / "panda.toml").joint_names == r.joint_names


def test_shipped_robots_are_package_data():
    """The robot files live inside the package (so the wheel carries them, issue 10 finding 16),
    and every one of them loads by its name."""
    package = Path(pipeline.__file__).resolve().parent
    assert Path(str(ROBOTS_DIR)).resolve() == package / "robot" / "robot_files"
    names = sorted(p.stem for p in (package / "robot" / "robot_files").glob("*.toml"))
    assert available_robots() == names and "panda" in names
    for name in names:
        assert load_robot(name).name == name


def test_an_install_without_robot_files_fails_in_one_line(tmp_path, monkeypatch):
    """A wheel built without its package data (finding 16) says so, not a FileNotFoundError."""
    monkeypatch.setattr(robots, "ROBOTS_DIR", tmp_path / "robot_files")
    assert available_robots() == []
    with pytest.raises(RobotError, match=r"^unknown robot 'panda': available: \(none\) \(in .*\)$"):
        load_robot("panda")


def test_check_positions():
    r = load_robot("panda")
    mid = (r.q_min + r.q_max) / 2
    assert r.check_positions(mid) == [] and r.check_positions(np.stack([mid, r.q_min, r.q_max], 1)) == []
    q = mid.copy()
    q[5] = 4.0
    (msg,) = r.check_positions(q, "via point")
    assert "\n" not in msg and "via point" in msg and r.joint_names[5] in msg and "4" in msg
    assert "-0.0175" in msg and "3.7525" in msg
    assert len(r.check_positions(np.zeros(3))) == 1


def _link(name, z):
    return (f'<link name="{name}"><inertial><origin xyz="0 0 {z}"/><mass value="1.0"/>'
            f'<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, parent, child):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>'
            f'<limit lower="-3" upper="3" effort="10" velocity="5"/></joint>')


#: A two-link arm with joints j1, j2 (GOOD's), the model of GOOD_DYNAMICS's ``arm.urdf``.
ARM_URDF = (f'<?xml version="1.0"?><robot name="two"><link name="base"/>{_link("l1", 0.1)}'
            f'{_link("l2", 0.1)}{_joint("j1", "base", "l1")}{_joint("j2", "l1", "l2")}</robot>')


def _write(tmp_path, text, urdf=ARM_URDF):
    """The robot file ``robot.toml`` and, beside it, its model ``arm.urdf``."""
    (tmp_path / "arm.urdf").write_text(urdf)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("old", "new", "key", "words"), [
    ("q_max = [1.0, 2.0]", "q_max = [1.0, 2.0, 3.0]", "joints.q_max", "names has 2"),
    ("v_max = [1.0, 2.0]", "v_max = [1.0, 0.0]", "joints.v_max[1]", "> 0"),
    ("a_max = [3.0, 4.0]", "a_max = [-3.0, 4.0]", "joints.a_max[0]", "> 0"),
    ("q_min = [-1.0, -2.0]", "q_min = [1.0, -2.0]", "joints.q_min[0]", "< joints.q_max[0]"),
    ("j_max = [10.0, 20.0]", 'j_max = [10.0, "fast"]', "joints.j_max[1]", "not a finite number"),
    ("j_max = [10.0, 20.0]", "j_max = [10.0, nan]", "joints.j_max[1]", "not a finite number"),
    ("j_max = [10.0, 20.0]", "j_max = 10.0", "joints.j_max", "array of 2 numbers"),
    ('units = "rad"', "units = 1", "units", "non-empty string"),
    ('units = "rad"', 'units = "rad"\ncolor = "red"', "color", "allowed"),
    ('names = ["j1", "j2"]', 'names = ["j1", "j1"]', "joints.names", "distinct"),
    ("[joints]", "[joint]", "joint", "allowed"),
    ("q_max = [1.0, 2.0]", "q_max = [1.0, 2.0", "robot.toml", "TOML"),
])
def test_bad_robot_files_fail_in_one_line(tmp_path, old, new, key, words):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(RobotError) as e:
        load_robot(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and key in msg and words in msg, msg
    assert isinstance(e.value, ValueError)


def test_panda_torque_limits_and_dynamic_model():
    r = load_robot("panda")
    assert r.has_dynamics and r.urdf == "example-robot-data:robots/panda_description/urdf/panda.urdf"
    assert r.tau_max.tolist() == [87.0] * 4 + [12.0] * 3 and r.tau_rate_max.tolist() == [1000.0] * 7


GOOD_DYNAMICS = GOOD.replace('units = "rad"', 'units = "rad"\nurdf = "arm.urdf"') + \
    "tau_max = [5.0, 6.0]\ntau_rate_max = [100.0, 200.0]\n"


def test_torque_limits_go_with_a_urdf(tmp_path):
    r = load_robot(_write(tmp_path, GOOD_DYNAMICS))
    assert r.urdf == str(tmp_path / "arm.urdf")
    assert r.tau_max.tolist() == [5.0, 6.0] and r.tau_rate_max.tolist() == [100, 200]
    plain = load_robot(_write(tmp_path, GOOD))
    assert not plain.has_dynamics and plain.tau_max is None and plain.urdf is None


@pytest.mark.parametrize(("old", "new", "key", "words"), [
    ("tau_max = [5.0, 6.0]", "tau_max = [5.0, -6.0]", "joints.tau_max[1]", "> 0"),
    ("tau_rate_max = [100.0, 200.0]", "tau_rate_max = [100.0]", "joints.tau_rate_max", "names has 2"),
    ("tau_rate_max = [100.0, 200.0]", "", "joints.tau_rate_max", "all or none"),
    ('urdf = "arm.urdf"', "", "urdf", "all or none"),
    ('urdf = "arm.urdf"', "urdf = 3", "urdf", "non-empty string"),
    ("tau_max = [5.0, 6.0]", "tau_max = [5.0, inf]", "joints.tau_max[1]", "not a finite number"),
])
def test_bad_torque_keys_fail_in_one_line(tmp_path, old, new, key, words):
    assert old in GOOD_DYNAMICS
    path = _write(tmp_path, GOOD_DYNAMICS.replace(old, new))
    with pytest.raises(RobotError) as e:
        load_robot(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and f": {key}: " in msg and words in msg, msg


GOOD_CONTROL = GOOD_DYNAMICS + "\n[control]\nkp = [400.0, 100.0]\nkd = [40.0, 20.0]\n"


def test_controller_gains_go_with_a_dynamic_model(tmp_path):
    r = load_robot(_write(tmp_path, GOOD_CONTROL))
    assert r.has_control and r.kp.tolist() == [400, 100] and r.kd.tolist() == [40, 20]
    assert not load_robot(_write(tmp_path, GOOD_DYNAMICS)).has_control
    panda = load_robot("panda")
    assert panda.has_control and panda.kp.tolist() == [400.0] * 7 and panda.kd.tolist() == [40.0] * 7


@pytest.mark.parametrize(("old", "new", "key", "words"), [
    ("kp = [400.0, 100.0]", "kp = [400.0, 0.0]", "control.kp[1]", "> 0"),
    ("kd = [40.0, 20.0]", "kd = [40.0]", "control.kd", "names has 2"),
    ("kd = [40.0, 20.0]", "", "control.kd", "go together"),
    ("kd = [40.0, 20.0]", "kd = [40.0, 20.0]\nki = [1.0, 1.0]", "control.ki", "unknown key"),
    ("kp = [400.0, 100.0]", 'kp = ["a", 1.0]', "control.kp[0]", "not a finite number"),
    ('urdf = "arm.urdf"\n', "", "control", "needs urdf"),
    ("[control]\nkp = [400.0, 100.0]\nkd = [40.0, 20.0]\n", "control = 3\n", "control", "must be a table"),
])
def test_bad_controller_gains_fail_in_one_line(tmp_path, old, new, key, words):
    assert old in GOOD_CONTROL
    text = GOOD_CONTROL.replace(old, new)
    if key == "control" and words == "needs urdf":  # no dynamic model at all
        text = text.replace("tau_max = [5.0, 6.0]\ntau_rate_max = [100.0, 200.0]\n", "")
    if words == "must be a table":  # a top-level key, before the tables
        text = text.replace("control = 3\n", "").replace('units = "rad"', 'units = "rad"\ncontrol = 3')
    path = _write(tmp_path, text)
    with pytest.raises(RobotError) as e:
        load_robot(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and f": {key}: " in msg and words in msg, msg


def test_good_file_and_unknown_names(tmp_path):
    r = load_robot(str(_write(tmp_path, GOOD)))
    assert r.dof == 2 and r.joint_names == ("j1", "j2") and r.a_max.tolist() == [3.0, 4.0]
    with pytest.raises(RobotError, match=r"^unknown robot 'ur5': available: .*panda") as e:
        load_robot("ur5")
    assert "\n" not in str(e.value)
    with pytest.raises(RobotError, match="no such robot file"):
        load_robot(tmp_path / "missing.toml")


# ----------------------------------------------------------------------------------------------
# retime_joint_path on Panda limits
# ----------------------------------------------------------------------------------------------

PANDA_ROBOT = load_robot("panda")
S = np.linspace(0.0, 1.0, 401)
H = 10 * S**3 - 15 * S**4 + 6 * S**5  # quintic rest-to-rest blend: q, q', q'' = 0 at both ends
DH = 30 * S**2 * (1 - S) ** 2


def straight_line(d, q0=None):
    """q_j(s) = q0_j + d_j H(s): a straight line in joint space (one constant joint if d_j = 0)."""
    q0 = (PANDA_ROBOT.q_min + PANDA_ROBOT.q_max) / 2 if q0 is None else q0
    return q0[:, None] + d[:, None] * H, d[:, None] * DH


def exact_line_optimum(d, v, a):
    """Along a straight line the path is H(s) itself under |H'| <= min v/|d|, |H''| <= min a/|d|."""
    m = d != 0
    return path_optimal_duration(H, np.min(v[m] / np.abs(d[m])), np.min(a[m] / np.abs(d[m])),
                                 dq_ds=DH, s=S)


def check_motion(r, Q, v, a, s=S):
    t = np.linspace(0.0, r.duration, 6001)
    P = r.evaluate(t)
    assert P.shape == (4, Q.shape[0], t.size)
    assert np.all(np.abs(P[1]) <= v[:, None] * (1 + 1e-3))
    assert np.all(np.abs(P[2]) <= a[:, None] * (1 + 1e-2))
    np.testing.assert_array_equal(P[0][:, 0], Q[:, 0])
    np.testing.assert_allclose(P[0][:, -1], Q[:, -1], atol=1e-12)
    np.testing.assert_allclose(P[1][:, [0, -1]], 0.0, atol=1e-12)
    # passes through Q at the sampled s
    ts = r.time_at(s)
    assert np.all(np.diff(ts) >= 0) and ts[0] == 0 and ts[-1] == pytest.approx(r.duration)
    np.testing.assert_allclose(r.evaluate(ts)[0], Q, rtol=0,
                               atol=1e-9 * np.max(np.ptp(Q, axis=1)) + 1e-12)


def test_single_moving_joint_matches_the_1dof_optimum():
    d = np.zeros(7)
    d[1] = -1.5
    Q, dQ = straight_line(d)
    v, a = PANDA_ROBOT.v_max, PANDA_ROBOT.a_max
    r = retime_joint_path(S, Q, dQ, v, a)
    lb = joint_lower_bound(S, Q, dQ, v, a)
    assert r.ok, r.status
    assert lb == pytest.approx(exact_line_optimum(d, v, a), rel=1e-12) and r.lower_bound == lb
    assert lb * (1 - 1e-3) <= r.duration <= lb * 1.02
    check_motion(r, Q, v, a)


@settings(max_examples=12, deadline=None)
@given(st.lists(st.floats(-1, 1).filter(lambda x: abs(x) > 0.02), min_size=6, max_size=6),
       st.integers(0, 6))
def test_seven_joints_one_constant(fracs, const):
    """From the middle of the joint ranges up to 0.45 of each range (inside the Panda's limits)."""
    span = PANDA_ROBOT.q_max - PANDA_ROBOT.q_min
    d = np.insert(np.array(fracs), const, 0.0) * 0.45 * span  # joint `const` does not move
    Q, dQ = straight_line(d)
    v, a = PANDA_ROBOT.v_max, PANDA_ROBOT.a_max
    r = retime_joint_path(S, Q, dQ, v, a)
    lb = joint_lower_bound(S, Q, dQ, v, a)
    exact = exact_line_optimum(d, v, a)  # the multi-DOF optimum of a straight line
    assert r.ok, r.status
    assert lb <= exact * (1 + 1e-12)
    assert r.duration >= lb * (1 - 1e-3) and r.duration >= exact * (1 - 1e-3)
    assert r.duration <= exact * 1.02
    assert r.peak_velocity[const] == 0 and r.peak_acceleration[const] == 0
    check_motion(r, Q, v, a)
    assert PANDA_ROBOT.check_positions(Q) == []


def test_curved_path_and_kinks():
    """A curved 2-joint path (not a line) and a kink: the same direction passes, a turn stops."""
    v, a = np.array([1.0, 2.0]), np.array([3.0, 5.0])
    Q = np.stack([np.sin(2 * S), H])
    dQ = np.stack([2 * np.cos(2 * S), DH])
    r = retime_joint_path(S, Q, dQ, v, a)
    lb = joint_lower_bound(S, Q, dQ, v, a)
    assert r.ok and lb * (1 - 1e-3) <= r.duration, (r.status, r.duration, lb)
    check_motion(r, Q, v, a)
    # straight line with a speed jump at s = 0.5 (same direction): no stop needed
    s = np.concatenate([np.linspace(0, 0.5, 201), np.linspace(0.5, 1, 201)])
    g = np.concatenate([np.linspace(0, 0.5, 201), 0.5 + 2 * np.linspace(0, 0.5, 201)])
    dg = np.concatenate([np.ones(201), 2 * np.ones(201)])
    Qk, dQk = np.stack([g, -g]), np.stack([dg, -dg])
    rk = retime_joint_path(s, Qk, dQk, v, a)
    lbk = joint_lower_bound(s, Qk, dQk, v, a)
    assert rk.ok and lbk * (1 - 1e-3) <= rk.duration <= lbk * 1.03, (rk.status, rk.duration, lbk)
    check_motion(rk, Qk, v, a, s=s)
    # a corner (joint 2 starts after joint 1 stops): the robot stops there, = sum of two moves
    dg1 = np.concatenate([np.ones(201), np.zeros(201)])
    dg2 = np.concatenate([np.zeros(201), np.ones(201)])
    Qc = np.stack([np.minimum(s, 0.5) * 2, np.maximum(s - 0.5, 0) * 2])
    rc = retime_joint_path(s, Qc, 2 * np.stack([dg1, dg2]), v, a)
    exact = sum(path_optimal_duration(np.array([0.0, 1.0]), v[j], a[j]) for j in range(2))
    assert rc.ok and exact * (1 - 1e-3) <= rc.duration <= exact * 1.03, (rc.status, rc.duration, exact)


def test_joint_path_failures_are_statuses():
    Q, dQ = straight_line(np.ones(7))
    v, a = PANDA_ROBOT.v_max, PANDA_ROBOT.a_max
    cases = [
        retime_joint_path(S, Q, dQ, v[:6], a),
        retime_joint_path(S, Q, dQ, v, -a),
        retime_joint_path(S, Q[:, :-1], dQ, v, a),
        retime_joint_path(S[::-1], Q, dQ, v, a),
        retime_joint_path(S, Q, dQ, v, a, gridpoints=1),
    ]
    for r in cases:
        assert r.status.startswith("error: ") and np.isnan(r.duration) and "\n" not in r.status
        assert np.isnan(r.evaluate([0.0])).all()
    with pytest.raises(ValueError, match="v_max"):
        joint_lower_bound(S, Q, dQ, v[:6], a)
    rest = retime_joint_path(S, np.ones((3, S.size)), np.zeros((3, S.size)), v[:3], a[:3])
    assert rest.ok and rest.duration == 0 and rest.evaluate([0.0, 1.0])[0].tolist() == [[1, 1]] * 3


# ----------------------------------------------------------------------------------------------
# ruckig's multi-DOF motion through the via pose (baselines/jerk_joints.py)
# ----------------------------------------------------------------------------------------------

_P = load_robot("panda")


def _pose(fracs):
    return _P.q_min + np.asarray(fracs) * (_P.q_max - _P.q_min)


_POSE = st.lists(st.floats(0.05, 0.95), min_size=7, max_size=7)


@settings(max_examples=25, deadline=None)
@given(_POSE, _POSE, _POSE)
def test_ruckig_through_the_via_pose_passes_it_within_limits_and_never_slower_than_a_stop(a, b, c):
    """Exact phases sampled densely: every waypoint passed (1e-9 rad), |v|, |a|, |j| within the
    Panda's limits (relative 1e-9), the duration between the slowest joint's own 1-DOF optimum
    through its via point (a lower bound: each joint alone) and the stop at the via pose."""
    from pipeline.baselines.jerk import ruckig_free_via
    from pipeline.baselines.jerk_joints import ruckig_joints

    q0, via, final = _pose(a), _pose(b), _pose(c)
    r = ruckig_joints(q0, via, final, _P.v_max, _P.a_max, _P.j_max)
    assert r.ok, r.status
    assert r.duration <= r.stop_duration and 0 <= r.scale <= 1 and 0 <= r.via_time <= r.duration
    alone = max(ruckig_free_via(q0[i], via[i], final[i], _P.v_max[i], _P.a_max[i], _P.j_max[i]).duration
                for i in range(7))
    assert r.duration >= alone * (1 - 1e-9)
    t = np.linspace(0.0, r.duration, 20001)
    X = r.evaluate(t)
    assert X.shape == (4, 7, t.size)
    np.testing.assert_allclose(X[0, :, 0], q0, atol=1e-9)
    np.testing.assert_allclose(X[0, :, -1], final, atol=1e-9)
    np.testing.assert_allclose(X[1:3, :, -1], 0, atol=1e-9)
    np.testing.assert_allclose(r.evaluate([r.via_time], order=0)[0, :, 0], via, atol=1e-9)
    for k, lim in ((1, _P.v_max), (2, _P.a_max), (3, _P.j_max)):
        assert np.all(np.abs(X[k]).max(axis=1) <= lim * (1 + 1e-9)), k
    np.testing.assert_allclose(r.evaluate([r.via_time], order=2)[1:, :, 0],
                               [r.via_velocity, r.via_acceleration], atol=1e-9)


def test_ruckig_joints_on_the_panda_motion_and_its_failures_are_statuses():
    """The shipped Panda motion: 0.769 s through the via pose against 1.029 s stopping there."""
    from pipeline.baselines.jerk_joints import ruckig_joints

    q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    via = [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2]
    final = [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]
    r = ruckig_joints(q0, via, final, _P.v_max, _P.a_max, _P.j_max)
    assert r.ok and r.duration == pytest.approx(0.76869, rel=1e-4)
    assert r.stop_duration == pytest.approx(1.02900, rel=1e-4)
    for bad in (ruckig_joints(q0, via, final[:3], _P.v_max, _P.a_max, _P.j_max),
                ruckig_joints(q0, via, final, -_P.v_max, _P.a_max, _P.j_max)):
        assert not bad.ok and np.isnan(bad.duration) and bad.status.startswith("error: ")
        assert "\n" not in bad.status and bad.evaluate([0.0]).shape == (4, 0, 1)


@pytest.mark.parametrize(("urdf", "words"), [
    (None, "/arm.urdf does not exist"),
    ("junk junk", "not a URDF Pinocchio can read: Error=XML_ERROR_PARSING_TEXT"),
    ("", "not a URDF Pinocchio can read"),
    ('<?xml version="1.0"?><robot name="x"></robot>', "No link elements found"),
    (ARM_URDF.replace('"j2"', '"elbow"'),
     "the robot file names joints j1, j2; the URDF has none of j2 (it has: j1, elbow)"),
    ('<robot name="x"><link name="a"/></robot>', "has none of j1, j2 (it has: no joints)"),
])
def test_a_robot_file_whose_urdf_is_missing_junk_or_other_joints_fails_at_load(tmp_path, capfd,
                                                                                urdf, words):
    """Issue 23: such a file ran (exit 0, NaN torques); now load_robot builds the model and says
    in one line what is wrong, with nothing of the URDF parser's own printing on stderr."""
    path = _write(tmp_path, GOOD_DYNAMICS, urdf="" if urdf is None else urdf)
    if urdf is None:
        (tmp_path / "arm.urdf").unlink()
    with pytest.raises(RobotError) as e:
        load_robot(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: urdf: {tmp_path / 'arm.urdf'}") and words in msg, msg
    assert capfd.readouterr().err == ""


def test_a_relative_urdf_is_the_robot_files_neighbour_from_any_directory(tmp_path, monkeypatch):
    path = _write(tmp_path, GOOD_DYNAMICS)
    monkeypatch.chdir(tmp_path.parent)
    r = load_robot(path)
    assert r.urdf == str(tmp_path / "arm.urdf")
    assert dynamics.arm_model(r.urdf, r.joint_names).dof == 2


def test_a_robot_file_without_a_urdf_needs_no_model(tmp_path):
    """Kinematic limits only: valid without any URDF (nothing to build)."""
    r = load_robot(_write(tmp_path, GOOD, urdf="junk"))
    assert not r.has_dynamics and r.urdf is None
