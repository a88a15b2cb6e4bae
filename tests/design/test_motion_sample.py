"""A multi-joint motion at a control rate: MotionDesign.sample and to_joint_trajectory equal each
joint's solution (and Williams', ruckig's motion) at k / rate, in the robot's units, by joint name."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline import solve
from pipeline.baselines.jerk_joints import ruckig_joints
from pipeline.design.motion import MotionDesign, motion_reference, williams_reference
from pipeline.design.result import Design
from pipeline.errors import UsageError
from pipeline.robot.robots import load_robot
from tests.core.test_sampling import _check_joint_trajectory

PANDA = load_robot("panda")
Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
VIA = np.array([0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2])
FINAL = np.array([1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5])
T_V, T_S = 1.5, 3.0
#: One shape for every joint (C1 at t_v = 1.5: a_v = 1.5 - log_1.91 1.5).
SHAPE = {"n": 2.0, "a": 2.0, "n_v": 1.91, "a_v": 0.8734}


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def motion() -> MotionDesign:
    """A Panda motion with given shapes (no search), its ruckig motion computed."""
    best = [{"q0": float(Q0[j]), "via": float(VIA[j]), "final": float(FINAL[j]), "t_v": T_V,
             "t_s": T_S, **SHAPE} for j in range(PANDA.dof)]
    joints = [Design("optimal", "", b, {}) for b in best]
    return MotionDesign(t_v=T_V, t_s=T_S, joints=joints, slowest=None, status="optimal",
                        message="", ruckig=ruckig_joints(Q0, VIA, FINAL, PANDA.v_max, PANDA.a_max,
                                                         PANDA.j_max),
                        names=list(PANDA.joint_names),
                        waypoints={"q0": Q0, "via": VIA, "final": FINAL}, units=PANDA.units)


def test_a_motion_s_samples_are_each_joint_s_solution_by_its_name(motion):
    df = motion.sample(1000)
    names = list(PANDA.joint_names)
    assert list(df.columns) == ["t", *(f"{o}_{n}" for o in "qvaj" for n in names)]
    t = df["t"].to_numpy()
    assert t[-1] == T_S and np.array_equal(t[:-1], np.arange(t.size - 1) / 1000)
    for j, name in enumerate(names):
        s = solve(Q0[j], VIA[j], FINAL[j], T_V, T_S, **SHAPE)
        for k, o in enumerate("qvaj"):
            assert _relative(df[f"{o}_{name}"], s.evaluate(t, k, side="right")) <= 1e-12, (name, o)
    assert df.attrs["units"]["q"] == "rad" and df.attrs["joint_names"] == names


def test_a_motion_s_williams_and_ruckig_samples_are_their_own_motions(motion):
    df = motion.sample(500, "williams")
    t = df["t"].to_numpy()
    want = williams_reference(motion.waypoints, T_V, T_S)(t, order=3)
    assert _relative(df[[f"q_{n}" for n in PANDA.joint_names]].to_numpy().T, want[0]) <= 1e-12
    rk = motion.sample(500, "ruckig")
    assert rk["t"].iloc[-1] == motion.ruckig.duration
    want = motion.ruckig.evaluate(rk["t"].to_numpy(), order=3)
    assert _relative(rk[[f"a_{n}" for n in PANDA.joint_names]].to_numpy().T, want[2]) <= 1e-12


def test_a_motion_s_joint_trajectory_is_ros_s_layout_by_joint_name(motion):
    msg = motion.to_joint_trajectory(100)
    _check_joint_trajectory(msg, PANDA.dof)
    assert msg["joint_names"] == list(PANDA.joint_names)
    df = motion.sample(100)
    q = np.array([p["positions"] for p in msg["points"]])
    assert np.array_equal(q, df[[f"q_{n}" for n in PANDA.joint_names]].to_numpy())  # radians


def test_a_trajectory_the_motion_does_not_have_is_one_line(motion):
    with pytest.raises(UsageError, match="^method = 'toppra_torque': not computed"):
        motion.sample(100, "toppra_torque")
    with pytest.raises(UsageError, match="^method = 'nope': one of homotopy, williams"):
        motion_reference("nope", [d.best for d in motion.joints], T_V, T_S)
    with pytest.raises(UsageError, match="^rate = 0: samples a second"):
        motion.sample(0)
