"""ruckig through the via point (pipeline.baselines.jerk): the via state free, against an
independent dense brute force over (v, a); the velocity-only and stop variants; the motions
sampled against the limits (real ruckig solves, no mocks)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory
from scipy.optimize import minimize

from pipeline.baselines.jerk import VARIANTS, ruckig_best_via, ruckig_free_via, ruckig_through_via
from pipeline.baselines.optimum import rest_to_rest_time
from pipeline.baselines.registry import BASELINES

FIG8 = (30.0, 180.0, 120.0, 283.3, 1500.0, 9000.0)  # about Figure 8's own peaks
NOTES = (30.0, 180.0, 120.0, 200.0, 500.0, 5000.0)  # shared/NOTES.md's limits, |j| <= 5000


# --- the independent reference: a dense grid over (v, a) in the limits' box, then Nelder-Mead ----

class BruteForce:
    """min over the via state (v, a) in [-v_max, v_max] x [-a_max, a_max] of the two legs'
    total duration; a state ruckig rejects or can only leave by braking counts as inf."""

    def __init__(self, q0, via, final, v_max, a_max, j_max):
        self.pts, self.box = (q0, via, final), (v_max, a_max)
        self.otg, self.inp, self.traj = Ruckig(1), InputParameter(1), Trajectory(1)
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = [v_max], [a_max], [j_max]

    def leg(self, start, target):
        self.inp.current_position, self.inp.current_velocity, self.inp.current_acceleration = start
        self.inp.target_position, self.inp.target_velocity, self.inp.target_acceleration = target
        try:
            res = self.otg.calculate(self.inp, self.traj)
        except RuckigError:
            return math.inf
        if res not in (Result.Working, Result.Finished) or self.traj.profiles[0][0].brake.duration > 0:
            return math.inf
        return self.traj.duration

    def total(self, x):
        v, a = x
        if abs(v) > self.box[0] or abs(a) > self.box[1]:
            return math.inf
        q0, via, final = self.pts
        return (self.leg(([q0], [0.0], [0.0]), ([via], [v], [a]))
                + self.leg(([via], [v], [a]), ([final], [0.0], [0.0])))

    def minimum(self, n=61, starts=6):
        vs, as_ = np.linspace(-self.box[0], self.box[0], n), np.linspace(-self.box[1], self.box[1], n)
        grid = sorted((self.total((v, a)), (v, a)) for v in vs for a in as_)
        best = grid[0][0]
        step = np.array([vs[1] - vs[0], as_[1] - as_[0]])
        for _, x0 in grid[:starts]:
            x0 = np.array(x0)
            simplex = [x0, x0 + [step[0], 0.0], x0 + [0.0, step[1]]]
            r = minimize(self.total, x0, method="Nelder-Mead",
                         options=dict(initial_simplex=simplex, xatol=1e-9, fatol=1e-13, maxfev=600))
            best = min(best, r.fun)
        return best


# --- cases: via between q0 and final, beyond final (an interior extremum) or before q0 ---------

# millidegrees: distances 0 or >= 1e-3 (ruckig rounds distances near 1e-15 to no motion)
positions = st.integers(-300_000, 300_000).map(lambda k: k / 1000)
distances = st.integers(1_000, 300_000).map(lambda k: k / 1000)


@st.composite
def via_cases(draw):
    q0, final = draw(positions), draw(positions)
    where = draw(st.sampled_from(["between", "beyond final", "before q0"]))
    if where == "between":
        via = round(q0 + draw(st.floats(0.0, 1.0)) * (final - q0), 3)
    else:
        side = 1.0 if final >= q0 else -1.0
        via = final + side * draw(distances) if where == "beyond final" else q0 - side * draw(distances)
    return (q0, via, final, draw(st.floats(1.0, 1000.0)), draw(st.floats(1.0, 5000.0)),
            draw(st.floats(10.0, 1e5)))


# --- the known case ---------------------------------------------------------------------------

def test_the_via_state_free_on_figure_8s_waypoints():
    """Measured outside the project (ruckig 0.19.4, grid + Nelder-Mead): 1.32872 s with the via
    state free, 1.48237 s with the velocity only, under about Figure 8's peaks; 1.95223 s vs
    2.04997 s under 200 / 500 / 5000. The optimum turns at the via point at full deceleration."""
    r = ruckig_free_via(*FIG8)
    assert r.ok and r.duration == pytest.approx(1.32872, abs=1e-5)
    assert r.via_velocity == pytest.approx(0.0, abs=1e-6) and r.via_acceleration == pytest.approx(-1500.0)
    assert ruckig_best_via(*FIG8).duration == pytest.approx(1.48237, abs=1e-5)
    assert ruckig_free_via(*NOTES).duration == pytest.approx(1.95223, abs=1e-5)
    assert ruckig_best_via(*NOTES).duration == pytest.approx(2.04997, abs=1e-5)
    assert ruckig_through_via(*NOTES).duration == pytest.approx(2.0500, abs=1e-4)
    assert r.duration == pytest.approx(BruteForce(*FIG8).minimum(), rel=1e-6)


# --- against the brute force ------------------------------------------------------------------

@settings(max_examples=200, deadline=None, derandomize=True)
@given(via_cases())
def test_the_free_via_state_is_the_brute_force_optimum(case):
    """Within 1e-4 relative of a dense grid over (v, a) polished by Nelder-Mead, both ways: not
    slower (the search finds the optimum), not faster (its motion is feasible: the limits are
    checked on samples in the test below)."""
    r = ruckig_free_via(*case)
    assert r.ok, r.status
    ref = BruteForce(*case).minimum()
    assert r.duration <= ref * (1 + 1e-4), (r.duration, ref)
    assert r.duration >= ref * (1 - 1e-4) - 1e-9, (r.duration, ref)  # no motion: ref ~1e-13


# --- the variants and the motion --------------------------------------------------------------

def _check_motion(r, case):
    """The motion passes q0, the via point (at via_time, in the via state) and final, from and
    to rest, within |v|, |a|, |j| (sampled densely and at the phase edges)."""
    q0, via, final, v_max, a_max, j_max = case
    edges = np.concatenate([sg.t0 + np.concatenate([[0.0], np.cumsum(sg.t)]) for sg in r._segments])
    t = np.unique(np.concatenate([np.linspace(0.0, r.duration, 2001), edges, [r.via_time]]))
    P = r.evaluate(t)
    scale = 1e-9 * (1 + abs(q0) + abs(via) + abs(final))
    start, end = r.evaluate([0.0, r.duration]).T
    assert start.tolist()[:3] == pytest.approx([q0, 0.0, 0.0], abs=scale)
    assert end.tolist()[:3] == pytest.approx([final, 0.0, 0.0], abs=scale * (1 + v_max))
    at_via = r.evaluate([r.via_time])[:3, 0]
    assert at_via[0] == pytest.approx(via, abs=1e-6 * (1 + abs(via)))
    assert at_via[1] == pytest.approx(r.via_velocity, abs=1e-6 * v_max)
    assert 0.0 <= r.via_time <= r.duration
    assert np.max(np.abs(P[1])) <= v_max * (1 + 1e-9)
    assert np.max(np.abs(P[2])) <= a_max * (1 + 1e-9)
    assert np.max(np.abs(P[3])) <= j_max * (1 + 1e-9)
    assert r.peak_velocity <= v_max * (1 + 1e-9) and r.peak_acceleration <= a_max * (1 + 1e-9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(via_cases())
def test_free_is_never_slower_than_velocity_only_nor_that_than_a_stop(case):
    stop, velocity, free = (VARIANTS[k](*case) for k in ("ruckig_stop", "ruckig_velocity", "ruckig"))
    assert stop.ok and velocity.ok and free.ok, (stop.status, velocity.status, free.status)
    assert free.duration <= velocity.duration <= stop.duration
    assert velocity.via_acceleration == 0.0 and stop.via_velocity == stop.via_acceleration == 0.0
    for r in (stop, velocity, free):
        _check_motion(r, case)
    _, _, _, v_max, a_max, j_max = case
    assert abs(free.via_acceleration) <= a_max
    assert abs(free.via_velocity) + free.via_acceleration ** 2 / (2 * j_max) <= v_max * (1 + 1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(via_cases())
def test_without_a_jerk_limit_the_free_state_is_the_velocity_only_search(case):
    """j_max = inf: the acceleration may jump, so only the velocity at the via point matters;
    a via point on the way costs nothing (one rest-to-rest move)."""
    q0, via, final, v_max, a_max, _ = case
    free, velocity = ruckig_free_via(*case[:5], math.inf), ruckig_best_via(*case[:5], math.inf)
    assert free.ok and free.duration == velocity.duration and free.via_acceleration == 0.0
    if (via - q0) * (final - via) >= 0:
        assert free.duration == pytest.approx(float(rest_to_rest_time(abs(final - q0), v_max, a_max)),
                                              rel=1e-6, abs=1e-12)


def test_a_via_point_on_the_way_is_the_direct_motion():
    """Between q0 and final the optimum is the rest-to-rest motion q0 -> final itself, read at
    its crossing of the via point (where T(v, a) has a cusp)."""
    case = (-12.0, 5.0, 30.0, 21.07, 35.4, 150.96)  # Figure 2's waypoints under its peaks
    r, direct = ruckig_free_via(*case), ruckig_through_via(-12.0, 30.0, 30.0, *case[3:])
    assert r.duration == direct.duration and 0 < r.via_time < r.duration
    assert direct.evaluate([r.via_time])[:3, 0].tolist() == pytest.approx(
        [5.0, r.via_velocity, r.via_acceleration], abs=1e-9)
    assert r.via_velocity == 21.07 and r.via_acceleration == 0.0  # in the cruise
    # crossing while accelerating: two legs through that state take as long (each is a part of
    # the direct motion, time-optimal for its own ends)
    r = ruckig_free_via(-12.0, -8.0, 30.0, *case[3:])
    assert 0 < r.via_velocity < 21.07 and r.via_acceleration > 0
    legs = ruckig_through_via(-12.0, -8.0, 30.0, *case[3:], via_velocity=r.via_velocity,
                              via_acceleration=r.via_acceleration)
    assert legs.ok and legs.duration == pytest.approx(r.duration, rel=1e-9)
    assert legs.via_time == pytest.approx(r.via_time, rel=1e-9)


def test_a_via_state_without_a_feasible_motion_is_a_status():
    """|v| + a^2 / (2 j) > v_max or |a| > a_max at the via point: no motion keeps the limits."""
    for v, a in [(200.0, 400.0), (0.0, 600.0), (-150.0, -1000.0)]:
        r = ruckig_through_via(*NOTES, via_velocity=v, via_acceleration=a)
        assert not r.ok and r.status.startswith("error: via state") and math.isnan(r.duration), r.status
    for f in VARIANTS.values():  # invalid input: the same status from every variant
        r = f(0, 1, 2, 1.0, -1.0, 1.0)
        assert not r.ok and r.status == "error: a_max must be > 0 (got -1.0)"


# --- the registry -----------------------------------------------------------------------------

def test_the_three_variants_are_named_baselines():
    for name in ("ruckig", "ruckig_velocity", "ruckig_stop"):
        m = BASELINES[name]
        assert m.columns == ("solve_time", "via_velocity", "via_acceleration")
        assert "free at the via point" in m.description and m.title.startswith("Ruckig")
        assert [f"{name}_via_velocity", f"{name}_via_acceleration"] == m.result_columns()[4:6]
    assert len({BASELINES[k].color for k in BASELINES}) == len(BASELINES)


def test_a_study_runs_the_three_variants(tmp_path):
    """Figure 8 through the pipeline with all three on: one set of columns each, free <=
    velocity only <= stop, and the state at the via point in the table."""
    from pipeline.run.runner import read_results
    from tests.support.runs import run_cli

    study = tmp_path / "ruckig.toml"
    study.write_text('name = "ruckig"\n[inputs]\nq0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\n'
                     't_s = 3.0\nn = 81.7467\na = 2.4\nn_v = 1.91\na_v = 0.8734\n'
                     '[baselines]\nruckig = true\nruckig_velocity = true\nruckig_stop = true\n')
    r = run_cli("run", study, "--data", tmp_path / "run", "--no-recordings", "--workers", 1)
    assert r.returncode == 0, r.stderr
    row = read_results(tmp_path / "run").iloc[0]
    d = {k: row[f"{k}_duration"] for k in ("ruckig", "ruckig_velocity", "ruckig_stop")}
    assert all(row[f"{k}_status"] == "ok" for k in d)
    assert d["ruckig"] < d["ruckig_velocity"] <= d["ruckig_stop"]
    assert row["ruckig_ratio"] == pytest.approx(row["t_s"] / d["ruckig"])
    assert row["ruckig_via_velocity"] == pytest.approx(0.0, abs=1e-6)
    assert row["ruckig_via_acceleration"] < 0 and row["ruckig_velocity_via_acceleration"] == 0.0
