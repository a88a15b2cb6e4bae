"""The tracking simulation (pipeline.simulation) on the real Panda model: energy, the integrator's
order, the controller, saturation, and the tracking columns of a motion (real Pinocchio)."""

import numpy as np
import pinocchio as pin
import pytest

from pipeline.design.motion import homotopy_reference, williams_reference
from pipeline.dynamics import arm_model, inverse_dynamics
from pipeline.robots import load_robot
from pipeline.simulation import RATE, integrate, time_grid, track

from .test_dynamics import PARAMS, T_S, T_V, WAYPOINTS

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


def test_zero_torque_conserves_the_energy_to_first_order_over_one_second():
    """The free Panda falling from its q0 pose (no torque; Pinocchio's ABA has no damping): the
    energy error of semi-implicit Euler stays within 5 % of the peak kinetic energy at 1 kHz
    (measured 3.9 %: 3.15 J of 82 J) and shrinks about in proportion to the step (measured
    3.15, 1.23, 0.50 J at 1, 0.5, 0.25 ms)."""
    errors = []
    for h in (1e-3, 5e-4, 2.5e-4):
        n = round(1.0 / h)
        q, v, tau = integrate(ARM, Q0, np.zeros(7), lambda k, q, v: np.zeros(7), h, n)
        assert q.shape == v.shape == (7, n + 1) and not tau.any()
        E = total_energy(q, v)
        kinetic = max(pin.computeKineticEnergy(ARM.model, ARM.data, q[:, k], v[:, k])
                      for k in range(0, n, 10))
        assert kinetic > 50  # the arm really falls: the test is not at rest
        errors.append(np.abs(E - E[0]).max())
        if h == 1e-3:
            assert errors[0] < 0.05 * kinetic
    assert errors[1] < 0.6 * errors[0] and errors[2] < 0.6 * errors[1], errors


@pytest.mark.parametrize("duration", [0.25, 0.5])
def test_the_exact_feed_forward_tracks_to_the_integrators_first_order(duration):
    """tau(t) = RNEA(q_ref, qdot_ref, qddot_ref) open loop (Williams' polynomial of the Panda
    motion, its first 0.25 / 0.5 s; beyond, the free arm's instability under gravity amplifies the
    O(h) error until it is not small): the error halves with the step (semi-implicit Euler is
    first order) and is below 1e-4 rad at 1 kHz (measured 4.9e-6, 6.9e-5)."""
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
    assert errors[0] < 1e-4
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all((orders > 0.9) & (orders < 1.1)), (errors, orders)


def test_computed_torque_tracks_the_whole_motion_to_first_order_without_saturation():
    """The closed loop (the Panda file's gains) on the designed homotopy motion (C1 at t_v, where
    the reference acceleration jumps): the error is first order in the step and ~1e-4 rad at
    1 kHz; the feedback keeps it there over the whole motion where open loop diverges."""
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
    orders = np.log2(np.array(errors[:-1]) / errors[1:])  # measured 0.89, 1.00 (where the
    assert np.all((orders > 0.8) & (orders < 1.2)), (errors, orders)  # grid meets t_v varies)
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
