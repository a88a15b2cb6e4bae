"""Joint torques with Pinocchio (pipeline.robot.dynamics), the torque-limited toppra baseline and the
torque columns of a robot study (real Pinocchio, real toppra, the real CLI; no mocks)."""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pipeline.baselines import retime_joint_path
from pipeline.baselines.toppra_joints import CERT_RTOL
from pipeline.baselines.toppra_torque import TORQUE_RTOL, retime_torque_path
from pipeline.baselines.williams import polynomial_profile, williams_coefficients
from pipeline.core.domain import INPUTS
from pipeline.core.paths import joint_path
from pipeline.core.shapes import c1_a_v, rest_a
from pipeline.core.solvers import solve_batch
from pipeline.design.motion import homotopy_profiles, homotopy_reference, retimed_profiles, williams_profiles
from pipeline.design.rows import DYNAMICS_RESULTS, ROBOT_RESULTS, TRACKING_RESULTS
from pipeline.errors import DomainError, RobotError
from pipeline.report import build_report
from pipeline.report.blocks import fmt
from pipeline.robot import robots
from pipeline.robot.dynamics import (
    Arm,
    arm_model,
    gravity,
    inverse_dynamics,
    resolve_urdf,
    torque_rate,
    torque_summary,
)
from pipeline.robot.robots import load_robot
from tests.support.runs import run_cli

PANDA = load_robot("panda")
ARM = arm_model(PANDA.urdf, PANDA.joint_names)
RNG = np.random.default_rng(14)

# the panda-via motion, as designed (C1 at t_v, rest at t_s) by a short search
T_V, T_S = 1.0245574589792161, 2.0491149179584323
WAYPOINTS = {"q0": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
             "via": [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2],
             "final": [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]}
SHAPES = [(2.0523, 1.6659), (2.0832, 1.0868), (1.8131, 1.1886), (1.5645, 5.2273), (3.4381, 1.4858),
          (2.0145, 1.2396), (11.8487, 1.2011)]  # (n, n_v); a, a_v from the rest and C1 rules
PARAMS = [{"q0": WAYPOINTS["q0"][j], "via": WAYPOINTS["via"][j], "final": WAYPOINTS["final"][j],
           "t_v": T_V, "t_s": T_S, "n": n, "a": rest_a(T_S, n), "n_v": n_v, "a_v": c1_a_v(T_V, n_v),
           "S_v": np.nan, "zeta": np.nan, "zeta_v": np.nan, "r": np.nan}
          for j, (n, n_v) in enumerate(SHAPES)]


def random_states(m):
    q = RNG.uniform(PANDA.q_min[:, None], PANDA.q_max[:, None], (7, m))
    return q, RNG.uniform(-2, 2, (7, m)), RNG.uniform(-10, 10, (7, m)), RNG.uniform(-500, 500, (7, m))


# ---------------------------------------------------------------------------- the model


def test_the_panda_model_is_the_installed_urdf_reduced_to_the_arm():
    assert ARM.dof == 7 and ARM.joint_names == PANDA.joint_names
    assert ARM.urdf.is_file() and ARM.urdf.name == "panda.urdf" and "example-robot-data" in str(ARM.urdf)
    assert ARM.model.effortLimit.tolist() == PANDA.tau_max.tolist()  # the datasheet's, in the URDF
    assert arm_model(PANDA.urdf, PANDA.joint_names) is ARM  # built once a process


@pytest.mark.parametrize(("spec", "words"), [
    ("no-such-distribution-x:robots/a.urdf", "is not installed"),
    ("example-robot-data:robots/no_such_robot.urdf", "has no file ending in"),
    ("/nonexistent/panda.urdf", "does not exist"),
])
def test_a_missing_urdf_is_one_line(spec, words):
    with pytest.raises(RobotError) as e:
        resolve_urdf(spec)
    assert "\n" not in str(e.value) and spec in str(e.value) and words in str(e.value)


def test_joints_the_urdf_lacks_are_one_line():
    with pytest.raises(RobotError, match=r"the URDF has none of elbow \(it has: panda_joint1, .*"):
        arm_model(PANDA.urdf, ("panda_joint1", "elbow"))
    with pytest.raises(RobotError, match="in this order"):
        arm_model(PANDA.urdf, tuple(reversed(PANDA.joint_names)))


def test_rnea_at_rest_is_the_generalized_gravity():
    q, *_ = random_states(50)
    g = gravity(ARM, q)
    data = ARM.model.createData()
    for k in range(q.shape[1]):
        np.testing.assert_allclose(g[:, k], pin.computeGeneralizedGravity(ARM.model, data, q[:, k]),
                                   rtol=0, atol=1e-12)
    assert np.abs(g[1]).max() > 10  # gravity is in: the shoulder holds the arm


def test_the_vectorized_torques_equal_a_loop_over_samples():
    q, v, a, _ = random_states(300)
    data = ARM.model.createData()
    loop = np.stack([pin.rnea(ARM.model, data, q[:, k], v[:, k], a[:, k]) for k in range(300)], 1)
    np.testing.assert_array_equal(inverse_dynamics(ARM, q, v, a), loop)
    np.testing.assert_array_equal(inverse_dynamics(ARM, q[:, 3], v[:, 3], a[:, 3]), loop[:, 3])


def pendulum(mass, length, inertia_yy, g=9.81) -> Arm:
    """One revolute joint about y holding a body whose centre of mass hangs ``length`` below it."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "swing")
    model.appendBodyToJoint(j, pin.Inertia(mass, np.array([0.0, 0.0, -length]),
                                           np.diag([1e-3, inertia_yy, 1e-3])), pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, 0.0, -g])
    return Arm(model, model.createData(), pin.ModelPool(model, 1), None, ("swing",))


@settings(max_examples=30, deadline=None)
@given(st.floats(0.1, 10), st.floats(0.05, 2), st.floats(0, 0.5),
       st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_a_hand_built_pendulum_gives_m_g_l_sin_q_plus_its_inertia(mass, length, inertia, qva):
    """tau = (I_c + m l^2) qdd + m g l sin q (one joint: no velocity term)."""
    arm = pendulum(mass, length, inertia)
    q, v, a = (np.array([[x]]) for x in qva)
    tau = inverse_dynamics(arm, q, v, a)[0, 0]
    exact = (inertia + mass * length**2) * a[0, 0] + mass * 9.81 * length * np.sin(q[0, 0])
    assert tau == pytest.approx(exact, rel=1e-12, abs=1e-12)
    # and its rate: d/dt = (I_c + m l^2) qddd + m g l cos(q) qdot
    j = np.array([[0.7]])
    rate = torque_rate(arm, q, v, a, j)[0, 0]
    assert rate == pytest.approx((inertia + mass * length**2) * 0.7
                                 + mass * 9.81 * length * np.cos(q[0, 0]) * v[0, 0], rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------------------- along trajectories


def test_the_analytic_torque_rate_equals_a_finite_difference_along_the_motion():
    """dtau/dt by RNEA's partial derivatives against a central difference of tau(t) along the
    designed homotopy and Williams' polynomial (exact profiles at t +- h)."""
    t = np.linspace(0.05, T_S - 0.05, 40)
    t = t[np.abs(t - T_V) > 0.01]  # the homotopy's acceleration jumps at t_v
    h = 1e-5
    b = solve_batch({k: np.array([p[k] for p in PARAMS], float) for k in INPUTS})
    c = williams_coefficients(*(np.array(WAYPOINTS[k]) for k in ("q0", "via", "final")), T_V, T_S)
    for P in (lambda tt: b.profiles(np.broadcast_to(tt, (7, tt.size)), "left" if tt[0] < T_V
                                    else "right", order=3),
              lambda tt: polynomial_profile(c, np.broadcast_to(tt, (7, tt.size)))):
        for part in (t[t < T_V], t[t > T_V]):
            rate = torque_rate(ARM, *P(part))
            fd = (inverse_dynamics(ARM, *P(part + h)[:3]) - inverse_dynamics(ARM, *P(part - h)[:3])) / (2 * h)
            assert np.abs(rate).max() > 1
            np.testing.assert_allclose(rate, fd, rtol=0, atol=1e-6 * np.abs(rate).max())


def test_energy_of_a_rest_to_rest_swing_without_gravity_is_twice_the_peak_kinetic_energy():
    """No gravity: power tau qdot = d/dt (1/2 I qdot^2), positive then negative on a rest-to-rest
    quintic, so int |tau qdot| = I v_peak^2; the trapezoid rule on 20001 samples to 1e-6."""
    arm = pendulum(2.0, 0.5, 0.1, g=0.0)
    inertia = 0.1 + 2.0 * 0.25
    T, d = 1.3, 0.9
    t = np.linspace(0.0, T, 20001)
    x = t / T
    P = np.stack([d * (10 * x**3 - 15 * x**4 + 6 * x**5), d * (30 * x**2 - 60 * x**3 + 30 * x**4) / T,
                  d * (60 * x - 180 * x**2 + 120 * x**3) / T**2, d * (60 - 360 * x + 360 * x**2) / T**3])
    summary = torque_summary(arm, t, P[:, None, :], [100.0], [1000.0])
    v_peak = d * 1.875 / T
    assert summary.motion["energy"] == pytest.approx(inertia * v_peak**2, rel=1e-6)
    assert summary.motion["tau_jump"] == 0
    assert summary.joints["tau_peak"][0] == pytest.approx(inertia * d * 10 / np.sqrt(3) / T**2, rel=1e-6)
    assert summary.motion["tau_rate_peak"] == pytest.approx(inertia * 60 * d / T**3, rel=1e-9)


def test_a_c1_via_point_is_a_torque_jump_and_williams_has_none():
    t, P = homotopy_profiles(PARAMS, T_V, T_S)
    (k,) = np.flatnonzero(np.diff(t) == 0)
    assert t[k] == T_V and np.abs(P[1][:, k + 1] - P[1][:, k]).max() < 1e-9  # C1: velocity continuous
    s = torque_summary(ARM, t, P, PANDA.tau_max, PANDA.tau_rate_max)
    tau = s.tau
    assert s.motion["tau_jump"] == pytest.approx(np.abs(tau[:, k + 1] - tau[:, k]).max())
    assert s.motion["tau_jump"] > 0
    w = torque_summary(ARM, *williams_profiles(WAYPOINTS, T_V, T_S), PANDA.tau_max, PANDA.tau_rate_max)
    assert w.motion["tau_jump"] == 0
    for x in (s, w):
        assert 0 < x.motion["tau_peak_ratio"] < 1 and np.all(np.isfinite(list(x.motion.values())))


# the panda-via motion at its shortest t_s (studies/panda-via.toml, minimize = "t_s"): it starts
# abruptly, a ~2 ms wide spike of dtau/dt on joint 1 at t = 2.2 ms (and one on joint 7 at 1.2 ms)
# that 1001 samples (2 ms apart) miss
T_V_SHORT, T_S_SHORT = 1.0004767609288623, 2.0009535218577246
SHORT_SHAPES = [(2.0097953468906087, 1.018188979327936), (2.0402607614511052, 1.0178710594835296),
                (1.6820924556935684, 1.0207284545327648), (1.5579848645855578, 1.021266049188347),
                (24.916530416461963, 1.01423496644782), (1.9229846281554797, 1.0190253050249456),
                (20.630966651080016, 1.0091110632306761)]


def motion_params(waypoints, shapes, t_v, t_s):
    """Model inputs per joint of a C1, rest-at-t_s motion with per-joint shapes (n, n_v)."""
    return [{"q0": waypoints["q0"][j], "via": waypoints["via"][j], "final": waypoints["final"][j],
             "t_v": t_v, "t_s": t_s, "n": n, "a": rest_a(t_s, n), "n_v": n_v, "a_v": c1_a_v(t_v, n_v),
             "S_v": np.nan, "zeta": np.nan, "zeta_v": np.nan, "r": np.nan}
            for j, (n, n_v) in enumerate(shapes)]


def refined_and_dense(params, t_v, t_s, dense=80001):
    """The homotopy motion's torque summary on its 1001 samples, sampled and refined (its
    profile at any time), and on ``dense`` samples (the converged reference)."""
    f = homotopy_reference(params, t_v, t_s)
    t, P = homotopy_profiles(params, t_v, t_s)
    sampled = torque_summary(ARM, t, P, PANDA.tau_max, PANDA.tau_rate_max)
    refined = torque_summary(ARM, t, P, PANDA.tau_max, PANDA.tau_rate_max,
                             profile=lambda tt: f(tt, order=3))
    reference = torque_summary(ARM, *homotopy_profiles(params, t_v, t_s, samples=dense),
                               PANDA.tau_max, PANDA.tau_rate_max)
    return sampled, refined, reference


def test_the_torque_rate_spike_of_the_shortest_panda_via_motion_is_refined_to_the_dense_peak():
    """1001 samples give a peak |dtau/dt| of 67.01 N m/s; refined between the samples (exact
    dtau/dt at golden-section times) every joint's peak is within 0.5 % of 80,001 samples' (the
    motion's 69.442 against 69.436 measured; the samples' 3.5 % below), the refined peak never
    below the samples' and its torque peaks within 1e-6 of the dense ones (sampled: 5e-5)."""
    sampled, refined, reference = refined_and_dense(motion_params(WAYPOINTS, SHORT_SHAPES, T_V_SHORT,
                                                                  T_S_SHORT), T_V_SHORT, T_S_SHORT)
    dense = reference.joints["tau_rate_peak"]
    assert sampled.motion["tau_rate_peak"] < 0.99 * reference.motion["tau_rate_peak"]  # the spike
    np.testing.assert_allclose(refined.joints["tau_rate_peak"], dense, rtol=5e-3)
    assert refined.motion["tau_rate_peak"] == pytest.approx(reference.motion["tau_rate_peak"], rel=5e-3)
    assert refined.motion["tau_rate_ratio"] == pytest.approx(reference.motion["tau_rate_ratio"], rel=5e-3)
    assert np.all(refined.joints["tau_rate_peak"] >= sampled.joints["tau_rate_peak"])
    assert np.all(refined.joints["tau_peak"] >= sampled.joints["tau_peak"])
    np.testing.assert_allclose(refined.joints["tau_peak"], reference.joints["tau_peak"], rtol=1e-6)
    assert refined.motion["tau_peak_ratio"] == pytest.approx(reference.motion["tau_peak_ratio"], rel=1e-6)


@settings(max_examples=4, deadline=None)
@given(st.floats(2.05, 4.0), st.lists(st.tuples(st.floats(1.2, 5.0), st.floats(1.005, 4.0)),
                                      min_size=7, max_size=7))
def test_refined_torque_and_rate_peaks_of_random_motions_are_within_half_a_percent_of_dense(t_s, shapes):
    """Random C1 Panda motions through the panda-via poses (per-joint n in [1.2, 5], n_v in
    [1.005, 4], t_s in [2.05, 4], t_v = t_s / 2 > 1 as C1 needs; shapes outside the rules'
    domain skipped): every joint's refined torque and torque-rate peaks are within 0.5 % of
    80,001 samples' (measured <= 1e-6 on 8 random motions; the samples' up to 0.8 % off) and
    never below the 1001 samples'."""
    t_v = t_s / 2
    try:
        params = motion_params(WAYPOINTS, shapes, t_v, t_s)
    except DomainError:
        assume(False)
    sampled, refined, reference = refined_and_dense(params, t_v, t_s)
    for key in ("tau_peak", "tau_rate_peak"):
        np.testing.assert_allclose(refined.joints[key], reference.joints[key], rtol=5e-3, atol=1e-9)
        assert np.all(refined.joints[key] >= sampled.joints[key])


# ---------------------------------------------------------------------------- torque-limited toppra


@pytest.fixture(scope="module")
def path():
    return joint_path(PARAMS, T_V, T_S)


def dense_torque_ratio(r, tau_max):
    t = np.linspace(0.0, r.duration, 20001)
    P = r.evaluate(t, order=2)
    return np.max(np.abs(inverse_dynamics(ARM, *P)) / np.asarray(tau_max)[:, None], axis=1)


@pytest.mark.parametrize("scale", [1.0, 0.45, 0.4])
def test_torque_limited_toppra_is_never_faster_and_keeps_every_torque_limit(path, scale):
    """The Panda's own limits do not bind on this motion (scale 1, T equal to the kinematic one
    within toppra's tolerance); scaled down they do. Never below the same solver without the
    torque rows (the same discrete problem with fewer constraints), nor the certified kinematic
    retiming's T* by more than its tolerance; |tau| within TORQUE_RTOL of its limit at 20001
    samples."""
    s, Q, dQ = path
    lim = scale * PANDA.tau_max
    torque = retime_torque_path(s, Q, dQ, PANDA.v_max, PANDA.a_max, ARM, lim)
    same = retime_torque_path(s, Q, dQ, PANDA.v_max, PANDA.a_max)
    kin = retime_joint_path(s, Q, dQ, PANDA.v_max, PANDA.a_max)
    assert torque.ok and same.ok and kin.ok, (torque.status, same.status, kin.status)
    assert torque.gridpoints == same.gridpoints and torque.duration >= same.duration * (1 - 1e-12)
    assert torque.duration >= kin.duration * (1 - CERT_RTOL)
    assert torque.duration >= kin.lower_bound
    ratio = dense_torque_ratio(torque, lim)
    assert ratio.max() <= 1 + TORQUE_RTOL, ratio
    if scale == 1.0:
        assert torque.duration == pytest.approx(kin.duration, rel=2 * CERT_RTOL)
        assert ratio.max() < 0.6
    else:  # binding: slower than the kinematic optimum, some joint on its torque limit
        assert torque.duration > kin.duration * (1 + 2 * CERT_RTOL)
        assert ratio.max() > 0.99


def test_gravity_above_a_torque_limit_is_a_status(path):
    s, Q, dQ = path
    r = retime_torque_path(s, Q, dQ, PANDA.v_max, PANDA.a_max, ARM, 0.2 * PANDA.tau_max)
    assert not r.ok and np.isnan(r.duration) and r.status == "FailUncontrollable"
    bad = retime_torque_path(s, Q, dQ, PANDA.v_max, PANDA.a_max, ARM, PANDA.tau_max[:3])
    assert bad.status.startswith("error: ") and "\n" not in bad.status


def test_retimed_profiles_share_times_at_grid_points(path):
    s, Q, dQ = path
    r = retime_joint_path(s, Q, dQ, PANDA.v_max, PANDA.a_max)
    t, P = retimed_profiles(r)
    assert P.shape == (4, 7, t.size) and np.all(np.diff(t) >= 0)
    assert t[0] == pytest.approx(0, abs=1e-12) and t[-1] == pytest.approx(r.toppra_duration)
    np.testing.assert_allclose(P[:2], r.evaluate(t, order=1)[:, :, :], atol=1e-9)


# ---------------------------------------------------------------------------- the study


STUDY = """
name = "dyn-panda"
robot = "panda"
[inputs]
t_v = 1.5
t_s = 3.0
[joints]
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
via = [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2]
final = [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]
[design]
continuity = "C1"
rest = "v"
minimize = "j_peak"
population = 5
generations = 3
"""


@pytest.mark.slow
def test_the_panda_study_has_every_torque_column_finite(tmp_path):
    (tmp_path / "dyn-panda.toml").write_text(STUDY)
    r = run_cli("run", tmp_path / "dyn-panda.toml", "--data", tmp_path / "run", "--no-recordings")
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert len(df) == 7 and set(ROBOT_RESULTS) <= set(df.columns)
    assert df["robot_dynamics_status"].eq("ok").all()
    assert df["robot_toppra_torque_status"].isin(["ok", "refined"]).all()
    numeric = [*DYNAMICS_RESULTS, "robot_toppra_torque_duration", "robot_toppra_torque_ratio",
               "robot_dynamics_seconds", "joint_tau_max", "joint_tau_rate_max"]
    assert np.isfinite(df[numeric].to_numpy(float)).all()
    assert df["joint_tau_max"].tolist() == PANDA.tau_max.tolist()
    # the motion's worst joint is the worst of the joint rows; the motion is within its limits
    for p in ("", "williams_", "toppra_", "toppra_torque_"):
        assert df[f"robot_{p}tau_peak_ratio"].iloc[0] == pytest.approx(df[f"joint_{p}tau_peak_ratio"].max())
        assert df[f"robot_{p}tau_peak_ratio"].iloc[0] < 1
    first = df.iloc[0]
    assert first["robot_toppra_torque_duration"] >= first["robot_toppra_duration"] * (1 - CERT_RTOL)
    assert first["robot_toppra_torque_ratio"] == pytest.approx(
        first["t_s"] / first["robot_toppra_torque_duration"])
    # tracking (pipeline.robot.simulation) and ruckig's multi-DOF motion, with their torques
    assert df["robot_tracking_status"].eq("ok").all() and df["robot_ruckig_status"].eq("ok").all()
    numeric = [*TRACKING_RESULTS, "robot_tracking_seconds", "robot_ruckig_duration",
               "robot_ruckig_ratio", "joint_kp", "joint_kd"]
    assert np.isfinite(df[numeric].to_numpy(float)).all()
    for p in ("", "williams_", "toppra_", "toppra_torque_", "ruckig_"):
        assert df[f"robot_{p}track_max"].iloc[0] == pytest.approx(df[f"joint_{p}track_max"].max())
        assert df[f"robot_{p}track_rms"].iloc[0] == pytest.approx(df[f"joint_{p}track_rms"].max())
        assert 0 < df[f"robot_{p}track_max"].iloc[0] < 1e-2 and df[f"robot_{p}tau_sat_peak"].iloc[0] < 1
    assert first["robot_ruckig_duration"] < first["t_s"]
    assert first["robot_ruckig_ratio"] == pytest.approx(first["t_s"] / first["robot_ruckig_duration"])
    md = build_report(tmp_path / "run", tmp_path / "rep")["markdown"].read_text()
    assert "**Tracking (computed torque" in md and md.count(r"| ruckig (\|v\|, \|a\|, \|j\|) |") == 2
    assert f"t_s / T* = {fmt(first['robot_ruckig_ratio'])}" in md


def test_a_robot_study_whose_urdf_is_missing_is_one_line_at_load_with_nothing_written(tmp_path):
    """Issue 23: it ran to exit 0 with NaN torques; now the robot file fails when the study is
    loaded: exit 2, one line naming the robot file, the field and the file, no output dir."""
    robot = (tmp_path / "arm.toml")
    text = Path(str(robots.ROBOTS_DIR / "panda.toml")).read_text()
    robot.write_text(re.sub(r"^urdf = .*$", 'urdf = "gone/panda.urdf"', text, flags=re.M))
    (tmp_path / "dyn-panda.toml").write_text(STUDY.replace('robot = "panda"', 'robot = "arm.toml"'))
    r = run_cli("run", tmp_path / "dyn-panda.toml", "--data", tmp_path / "run", "--no-recordings")
    assert r.returncode == 2 and r.stdout == "", r.stderr
    assert r.stderr.splitlines() == [f"dyn-panda.toml: robot: {robot}: urdf: "
                                     f"{tmp_path / 'gone/panda.urdf'} does not exist (allowed: a "
                                     "file path or '<distribution>:<path in it>')"]
    assert not (tmp_path / "run").exists()
