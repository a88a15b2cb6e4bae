"""Sampling at a control rate: the times k / rate, Solution.sample equal to evaluate there, and
the ROS trajectory_msgs/JointTrajectory layout (field names, types, nanoseconds, units)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline import solve
from pipeline.core.sampling import MAX_RATE, check_rate, joint_trajectory, rate_times
from pipeline.errors import UsageError
from tests.support.strategies import via_cases

FIG8 = (30, 180, 120, 1.5, 3, 81.7467, 2.4, 1.91, 0.8734)
#: ROS 2 builtin_interfaces: Time/Duration ``sec`` is an int32, ``nanosec`` a uint32 below 1e9.
INT32 = 2**31 - 1


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@settings(max_examples=200, deadline=None)
@given(duration=st.floats(1e-3, 100.0), rate=st.floats(0.5, 20_000.0))
def test_rate_times_are_k_over_rate_up_to_the_end_and_the_end_last(duration, rate):
    t = rate_times(duration, rate)
    assert t[0] == 0.0 and t[-1] == duration
    assert np.all(np.diff(t) >= 1e-9)
    grid = t[:-1]
    assert np.array_equal(grid, np.arange(grid.size) / rate)  # k / rate, not accumulated
    # no grid time left out: the next one, (k + 1) / rate, is the end or within 1 ns of it; the
    # gap is rounded at the end's scale (17 - 339999 / 20000 = 5.0000000000165e-05, found by
    # the dev profile)
    assert duration - grid[-1] <= 1.0 / rate + 1e-9 + 4 * np.spacing(duration)


@pytest.mark.parametrize("rate", [0, -1.0, math.nan, math.inf, MAX_RATE * 2, "fast", None, True])
def test_a_bad_rate_is_one_line_naming_the_rate(rate):
    with pytest.raises(UsageError) as err:
        check_rate(rate)
    assert str(err.value).startswith("rate = ") and "\n" not in str(err.value)


def test_the_rate_option_is_named_as_the_command_line_gives_it():
    with pytest.raises(UsageError, match=r"^--rate nan: samples a second"):
        check_rate("nan", "--rate")


@pytest.mark.parametrize("case", [
    FIG8,
    (10, 25, 120, 1.5, 3, 12.65, 2.0, 1.91, "c1"),
    (30, None, 120, None, 3, 5.0, 2.0),  # point to point
    (30, [180, 90, 150], 120, [1, 2, 2.8], 4, 5, 1.5, [2.5, 3, 2], [0.3, 0.8, 1]),  # k = 3
], ids=["fig8", "c1", "point-to-point", "three-via"])
def test_solution_sample_is_evaluate_at_the_sample_times(case):
    s = solve(*case)
    df = s.sample(1000)
    assert list(df.columns) == ["t", "q", "v", "a", "j"]
    t = df["t"].to_numpy()
    assert t[-1] == s.t_s and np.allclose(t[:-1], np.arange(t.size - 1) / 1000, rtol=0, atol=0)
    for k, col in enumerate("qvaj"):
        assert _relative(df[col], s.evaluate(t, k, side="right")) <= 1e-12, col
    assert df.attrs["units"] == {"t": "s", "q": "deg", "v": "deg/s", "a": "deg/s^2",
                                 "j": "deg/s^3"}


@settings(max_examples=60, deadline=None)
@given(case=via_cases(), rate=st.floats(20.0, 2000.0))
def test_solution_sample_is_evaluate_at_k_over_rate_over_the_domain(case, rate):
    s = solve(**case)
    df = s.sample(rate)
    t = df["t"].to_numpy()
    assert t[-1] == s.t_s and np.array_equal(t[:-1], np.arange(t.size - 1) / rate)
    for k, col in enumerate("qvaj"):
        want = s.evaluate(t, k, side="right")  # profile(t, k): another order than sample's 3
        assert np.all(np.isfinite(want)) and _relative(df[col], want) <= 1e-12, col


def test_a_sample_at_a_via_time_is_the_right_limit():
    s = solve(*FIG8)  # C1 at t_v = 1.5: the acceleration jumps there
    df = s.sample(2)  # 0, 0.5, ..., 1.5, ...
    at = df.index[df["t"] == 1.5][0]
    assert df["a"][at] == s.evaluate(1.5, 2, side="right")
    assert df["a"][at] != s.evaluate(1.5, 2, side="left")


def test_a_solution_at_a_time_unit_samples_in_seconds():
    s = solve(30, 180, 120, 0.75, 1.5, 81.7467, 2.4, 1.91, 0.8734, time_unit=0.5)
    df = s.sample(500)
    assert df["t"].iloc[-1] == 1.5
    for k, col in enumerate("qvaj"):
        assert _relative(df[col], s.evaluate(df["t"].to_numpy(), k, side="right")) <= 1e-12


def _check_joint_trajectory(msg: dict, dof: int) -> None:
    """The trajectory_msgs/msg/JointTrajectory layout with ROS 2's field names and types."""
    assert set(msg) == {"header", "joint_names", "points"}
    assert set(msg["header"]) == {"stamp", "frame_id"} and isinstance(msg["header"]["frame_id"], str)
    assert set(msg["header"]["stamp"]) == {"sec", "nanosec"}
    assert len(msg["joint_names"]) == dof and all(isinstance(n, str) for n in msg["joint_names"])
    previous = -1
    for p in msg["points"]:
        assert set(p) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        for key in ("positions", "velocities", "accelerations"):
            assert len(p[key]) == dof and all(type(x) is float and math.isfinite(x) for x in p[key])
        assert p["effort"] == []
        d = p["time_from_start"]
        assert set(d) == {"sec", "nanosec"} and type(d["sec"]) is int and type(d["nanosec"]) is int
        assert 0 <= d["sec"] <= INT32 and 0 <= d["nanosec"] < 10**9
        ns = d["sec"] * 10**9 + d["nanosec"]
        assert ns > previous  # strictly increasing
        previous = ns


def test_a_joint_trajectory_has_ros_s_layout_and_radians():
    s = solve(*FIG8)
    msg = s.to_joint_trajectory(250, joint_name="axis")
    _check_joint_trajectory(msg, 1)
    assert msg["joint_names"] == ["axis"]
    df = s.sample(250)
    assert len(msg["points"]) == len(df)
    q = np.array([p["positions"][0] for p in msg["points"]])
    a = np.array([p["accelerations"][0] for p in msg["points"]])
    assert _relative(q, np.radians(df["q"])) <= 1e-15 and _relative(a, np.radians(df["a"])) <= 1e-15
    last = msg["points"][-1]["time_from_start"]
    assert (last["sec"], last["nanosec"]) == (3, 0)


def test_time_from_start_counts_nanoseconds_to_the_nearest():
    msg = joint_trajectory(np.array([0.0, 1.0 / 3.0, 2.5, 7.000000001]), np.zeros((4, 2, 4)),
                           ["a", "b"])
    times = [(p["time_from_start"]["sec"], p["time_from_start"]["nanosec"]) for p in msg["points"]]
    assert times == [(0, 0), (0, 333333333), (2, 500000000), (7, 1)]
