"""The tracking simulation (pipeline.robot.simulation) on the real Panda model and a URDF pendulum:
the plant's convergence (energy, sub-steps, an exact ODE solve), the zero-order hold's order, the
controller, saturation (real Pinocchio, scipy's solve_ivp as the second engine)."""

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from pipeline.design.motion import homotopy_reference, williams_reference
from pipeline.robot.dynamics import arm_model, inverse_dynamics
from pipeline.robot.robots import load_robot
from pipeline.robot.simulation import RATE, SUBSTEPS, integrate, time_grid, track, track_many
from tests.robot.test_dynamics import PARAMS, T_S, T_V, WAYPOINTS

PANDA = load_robot("panda")
ARM = arm_model(PANDA.urdf, PANDA.joint_names)
Q0 = np.array(WAYPOINTS["q0"])
NO_LIMIT = np.full(7, np.inf)


def total_energy(q, v):
    data = ARM.model.createData()
    return np.array([pin.computeKineticEnergy(ARM.model, data, q[:, k], v[:, k])
                     + pin.computePotentialEnergy(ARM.model, data, q[:, k]) for k in range(q.shape[1])])


def test_the_time_grid_ends_on_the_duration_at_no_less_than_the_rate():
    for T in (1.0, 2.0491149179584323, 0.0004, 3.00049):
        t = time_grid(T)
        assert t[0] == 0 and t[-1] == T and np.all(np.diff(t) <= 1 / RATE * (1 + 1e-12))
        assert t.size - 1 == max(1, int(np.ceil(T * RATE - 1e-9)))


def test_zero_torque_conserves_the_energy_to_fourth_order_in_the_sub_step():
    """The free Panda falling from its q0 pose for 1 s (no torque; Pinocchio's ABA has no
    damping): RK4's energy error is below 1e-7 of the peak kinetic energy at one 1 ms sub-step
    (measured 2.95e-6 J of 79 J) and falls ~16-fold a halving of the sub-step (measured 2.95e-6,
    1.75e-7, 1.06e-8 J at 1, 2, 4 sub-steps)."""
    errors = []
    for substeps in (1, 2, 4):
        q, v, tau = integrate(ARM, Q0, np.zeros(7), lambda k, q, v: np.zeros(7), 1e-3, 1000, substeps)
        assert q.shape == v.shape == (7, 1001) and not tau.any()
        E = total_energy(q, v)
        kinetic = max(pin.computeKineticEnergy(ARM.model, ARM.data, q[:, k], v[:, k])
                      for k in range(0, 1000, 10))
        assert kinetic > 50  # the arm really falls: the test is not at rest
        errors.append(np.abs(E - E[0]).max())
        if substeps == 1:
            assert errors[0] < 1e-7 * kinetic
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all((orders > 3.5) & (orders < 4.5)), (errors, orders)


@pytest.mark.parametrize("duration", [0.25, 0.5])
def test_the_held_exact_feed_forward_tracks_to_first_order_in_the_control_period(duration):
    """tau_k = RNEA(q_ref, qdot_ref, qddot_ref)(t_k) held over each control period, open loop
    (Williams' polynomial of the Panda motion, its first 0.25 / 0.5 s; beyond, the free arm's
    instability under gravity amplifies the error until it is not small): the plant converged,
    the error is the hold's, first order in the period (measured orders 1.000-1.001), below
    5e-4 rad at 1 kHz (measured 2.0e-4, 3.8e-4)."""
    f = williams_reference(WAYPOINTS, T_V, T_S)
    errors = []
    for rate in (1000, 2000, 4000):
        t = time_grid(duration, rate)
        R = f(t)
        ff = inverse_dynamics(ARM, *R)
        q, _, tau = integrate(ARM, R[0][:, 0], R[1][:, 0], lambda k, q, v, ff=ff: ff[:, k],
                              t[1] - t[0], t.size - 1)
        np.testing.assert_array_equal(tau, ff[:, :-1])
        errors.append(np.abs(R[0] - q).max())
    assert errors[0] < 5e-4
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all((orders > 0.95) & (orders < 1.05)), (errors, orders)


@pytest.mark.parametrize(("reference", "scale"), [("homotopy", np.inf), ("homotopy", 1.0),
                                                   ("williams", 0.42)])
def test_halving_the_sub_step_changes_the_maximum_error_by_far_less_than_one_percent(reference, scale):
    """The plant is converged at the default sub-steps: on the Panda motion (the design, C1 at
    t_v; Williams' polynomial at 0.42 of tau_max, near saturation) halving the RK4 sub-step twice
    changes the maximum tracking error by < 1e-6 relative (measured 3e-9)."""
    f = (homotopy_reference(PARAMS, T_V, T_S) if reference == "homotopy"
         else williams_reference(WAYPOINTS, T_V, T_S))
    t = time_grid(T_S)
    R = f(t)
    runs = [track(ARM, t, R, PANDA.kp, PANDA.kd, scale * PANDA.tau_max, substeps=s)
            for s in (SUBSTEPS, 2 * SUBSTEPS, 4 * SUBSTEPS)]
    e = np.array([r.motion["track_max"] for r in runs])
    assert 1e-5 < e[0] < 1e-3
    assert np.all(np.abs(e[:-1] / e[1:] - 1) < 1e-6), e
    np.testing.assert_allclose(runs[0].error, runs[-1].error, rtol=0, atol=1e-6 * e[-1])


# ---------------------------------------------------------------------------- a URDF pendulum

MASS, LENGTH, I_C, G = 1.3, 0.4, 0.02, 9.81
INERTIA = I_C + MASS * LENGTH**2  # about the joint axis
PENDULUM_URDF = f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="bob">
    <inertial><origin xyz="0 0 {-LENGTH}"/><mass value="{MASS}"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="{I_C}" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="swing" type="revolute"><parent link="base"/><child link="bob"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    path = tmp_path_factory.mktemp("pendulum") / "pendulum.urdf"
    path.write_text(PENDULUM_URDF)
    return arm_model(str(path), ("swing",))


def exact_hold(x, tau, h):
    """The pendulum I q'' + m g l sin q = tau over one period, solve_ivp at rtol 1e-12."""
    s = solve_ivp(lambda _, y: [y[1], (tau - MASS * G * LENGTH * math.sin(y[0])) / INERTIA],
                  (0.0, h), x, method="DOP853", rtol=1e-12, atol=1e-14)
    return s.y[:, -1]


def test_the_plant_under_a_held_torque_is_the_pendulums_exact_motion(pendulum):
    """A known torque tau_k = 1 + 3 sin(4 t_k), held over each 1 ms period for 2 s: q, qdot at the
    control instants equal the pendulum ODE solved by scipy (DOP853, rtol 1e-12) period by period
    to 1e-9 (measured 1.1e-11 rad, 4.0e-11 rad/s; the swing is 2.1 rad)."""
    t = time_grid(2.0)
    h = t[1] - t[0]
    torques = 1.0 + 3.0 * np.sin(4.0 * t[:-1])
    q, v, _ = integrate(pendulum, np.array([0.3]), np.array([0.0]),
                        lambda k, q, v: np.array([torques[k]]), h, t.size - 1)
    x = [np.array([0.3, 0.0])]
    for tau in torques:
        x.append(exact_hold(x[-1], tau, h))
    X = np.array(x).T
    assert np.abs(X[0]).max() > 2
    np.testing.assert_allclose(q[0], X[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[0], X[1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("tau_max", [np.inf, 4.0])
def test_tracking_a_pendulum_is_the_sampled_data_loop_solved_exactly(pendulum, tau_max):
    """The whole loop on the pendulum (a quintic swing of 1.5 rad in 0.8 s; unsaturated, and at
    4 N m where gravity's 5.1 N m at the end saturates it): the controller in closed form
    (I (qdd_ref + kp e + kd edot) + m g l sin q, clipped) sampled at 1 kHz, the plant by
    solve_ivp: the errors at the control instants agree to 1e-10 rad (measured 1.2e-12; the
    error itself 9.8e-5 and 7.8e-4 rad), the applied torques to 1e-9 N m."""
    T, d, kp, kd = 0.8, 1.5, 400.0, 40.0
    t = time_grid(T)
    h, x = t[1] - t[0], t / T
    R = np.stack([d * (10 * x**3 - 15 * x**4 + 6 * x**5), d * (30 * x**2 - 60 * x**3 + 30 * x**4) / T,
                  d * (60 * x - 180 * x**2 + 120 * x**3) / T**2])
    run = track(pendulum, t, R[:, None, :], [kp], [kd], [tau_max])
    state, applied, peak = [np.zeros(2)], [], 0.0
    for k in range(t.size - 1):
        q, v = state[-1]
        cmd = INERTIA * (R[2, k] + kp * (R[0, k] - q) + kd * (R[1, k] - v)) + MASS * G * LENGTH * math.sin(q)
        peak = max(peak, abs(cmd))
        applied.append(min(max(cmd, -tau_max), tau_max))
        state.append(exact_hold(state[-1], applied[-1], h))
    e = R[0] - np.array(state)[:, 0]
    np.testing.assert_allclose(run.error[0], e, rtol=0, atol=1e-10)
    np.testing.assert_allclose(run.tau[0], applied, rtol=0, atol=1e-9)
    assert run.motion["track_max"] == pytest.approx(np.abs(e).max(), rel=1e-6)
    assert run.motion["tau_sat_peak"] == pytest.approx(peak / tau_max, rel=1e-9)
    assert (run.motion["tau_sat_peak"] > 1) == np.isfinite(tau_max)


def test_computed_torque_tracks_the_whole_motion_to_first_order_without_saturation():
    """The closed loop (the Panda file's gains) on the designed homotopy motion (C1 at t_v, where
    the reference acceleration jumps), the plant converged: the error is the zero-order hold's,
    first order in the control period and ~3e-4 rad at 1 kHz (measured 3.3e-4, orders 0.995,
    0.997); the feedback keeps it there over the whole motion where open loop diverges."""
    f = homotopy_reference(PARAMS, T_V, T_S)
    errors = []
    for rate in (1000, 2000, 4000):
        t = time_grid(T_S, rate)
        run = track(ARM, t, f(t), PANDA.kp, PANDA.kd, NO_LIMIT)
        assert run.motion["track_max"] == pytest.approx(run.joints["track_max"].max())
        assert run.motion["track_rms"] == pytest.approx(run.joints["track_rms"].max())
        assert np.all(run.joints["track_rms"] <= run.joints["track_max"])
        errors.append(run.motion["track_max"])
    assert 1e-5 < errors[0] < 1e-3
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all((orders > 0.95) & (orders < 1.05)), (errors, orders)
    assert run.motion["tau_sat_peak"] < 1  # the Panda's limits are far (no saturation here)


def test_saturation_caps_the_applied_torques():
    """With limits below what the motion needs, the applied torques never pass them, the
    commanded peak does (tau_sat_peak > 1) and the error grows by orders of magnitude."""
    f = williams_reference(WAYPOINTS, T_V, T_S)
    t = time_grid(T_S)
    free = track(ARM, t, f(t), PANDA.kp, PANDA.kd, NO_LIMIT)
    lim = 0.3 * PANDA.tau_max  # gravity alone needs ~0.4 of joint 2's limit on this motion
    cut = track(ARM, t, f(t), PANDA.kp, PANDA.kd, lim)
    assert np.all(np.abs(cut.tau) <= lim[:, None])
    assert np.any(np.isclose(np.abs(cut.tau), lim[:, None], rtol=0, atol=0))  # it really binds
    assert cut.motion["tau_sat_peak"] > 1 and free.motion["tau_sat_peak"] < 1
    assert cut.motion["track_max"] > 100 * free.motion["track_max"]
    # unsaturated, the applied torque is the commanded one
    same = track(ARM, t, f(t), PANDA.kp, PANDA.kd, PANDA.tau_max)
    np.testing.assert_array_equal(same.tau, free.tau)


def test_runs_tracked_side_by_side_are_each_the_run_alone():
    """track_many (a motion's trajectories as the columns of one batch; grids of different
    lengths and steps, a finished run held) gives each run as track gives it alone, to 1e-12."""
    fh, fw = homotopy_reference(PARAMS, T_V, T_S), williams_reference(WAYPOINTS, T_V, T_S)
    runs = [(t, f(t)) for t, f in ((time_grid(T_S), fh), (time_grid(0.6 * T_S), fw),
                                   (time_grid(T_S, 1500.0), fw))]
    lim = 0.42 * PANDA.tau_max
    together = track_many(ARM, runs, PANDA.kp, PANDA.kd, lim)
    for (t, R), run in zip(runs, together, strict=True):
        alone = track(ARM, t, R, PANDA.kp, PANDA.kd, lim)
        assert run.error.shape == alone.error.shape == (7, t.size) and run.tau.shape == (7, t.size - 1)
        np.testing.assert_allclose(run.error, alone.error, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.tau, alone.tau, rtol=0, atol=1e-9)
        for key in ("track_max", "track_rms", "tau_sat_peak"):
            assert run.motion[key] == pytest.approx(alone.motion[key], rel=1e-9)
