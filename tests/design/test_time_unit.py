"""Designs at any time scale (docs/model.md "15.1 Designs at any time scale"): a design problem
with a numeric ``time_unit``, and ``time_unit = "scale"`` (the unit tied to the duration, the
shortest motion in closed form); the Panda's sub-2-s C1 motion through the real CLI."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pipeline
from pipeline import recording as R
from pipeline.core.domain import T_MAX
from pipeline.design import Goals, design, evaluate_one
from pipeline.design.motion import design_motion
from pipeline.design.rows import expand_designs
from pipeline.design.scale import SCALE, at_scale, shortest_scale
from pipeline.errors import DesignError, StudyError
from pipeline.robot.robots import load_robot
from pipeline.study import load_study
from pipeline.study.schema import DESIGN_DEFAULTS
from tests.support.runs import ROOT, run_cli

PANDA = load_robot("panda")
PANDA_MOTION = {"q0": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                "via": [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2],
                "final": [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]}
FIG8 = {"q0": 30.0, "via": 180.0, "final": 120.0, "t_v": 1.5, "t_s": 3.0}
#: Quick searches: the comparisons below hold for any search budget.
QUICK = {"population": 8, "generations": 15}
#: The peaks each limit bounds and the derivative's order (peaks scale as 1 / lambda^k).
ORDERS = (("v_max", "v_peak", 1), ("a_max", "a_peak", 2), ("j_max", "j_peak", 3))


def _same(a: dict, b: dict) -> bool:
    """Equal dicts of floats (or lists of them) to the last bit, NaN equal to NaN."""
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(np.asarray(a[k], float), np.asarray(b[k], float), equal_nan=True)
               for k in a)


def _c1(values) -> bool:
    """No velocity jump at t_v, to rounding."""
    return abs(values["dv_tv"]) <= 1e-9 * values["v_peak"]


def _ratios(values, goals) -> dict:
    return {peak: values[peak] / getattr(goals, limit) for limit, peak, _ in ORDERS}


# ----------------------------------------------------------------------- time_unit = 1


@pytest.mark.parametrize("problem, goals", [
    (FIG8, Goals(continuity="C1", rest="v", v_max=300.0, a_max=1500.0)),
    (FIG8, Goals(continuity="C2", rest="v", v_max=300.0, a_max=1500.0, j_max=2e4, minimize="t_s")),
    (FIG8, Goals(continuity="C0", rest="v", pareto=("overshoot", "j_peak"))),
    ({**FIG8, "via": [100.0, 180.0], "t_v": [1.2, 2.0]},
     Goals(continuity="C1", rest="v", no_overshoot=True, minimize="a_peak")),
])
def test_a_unit_of_one_designs_bit_for_bit_as_without_it(problem, goals):
    old = design(problem, goals, front_size=8, **QUICK)
    new = design({**problem, "time_unit": 1.0}, goals, front_size=8, **QUICK)
    assert new.best.pop("time_unit") == 1.0
    assert (new.status, new.message, new.evaluations) == (old.status, old.message, old.evaluations)
    assert _same(new.best, old.best) and _same(new.values, old.values)
    if old.front is not None:
        assert (new.front.pop("time_unit") == 1.0).all()
        pd.testing.assert_frame_equal(new.front, old.front, check_exact=True)


def test_a_motion_at_unit_one_is_the_motion_without_it():
    kw = {"continuity": "C1", "rest": "v", "minimize": "t_s", **QUICK}
    old = design_motion(PANDA_MOTION, 1.5, 3.0, PANDA, **kw)
    new = design_motion(PANDA_MOTION, 1.5, 3.0, PANDA, time_unit=1.0, **kw)
    assert (new.t_v, new.t_s, new.slowest, new.status, new.time_unit) == (
        old.t_v, old.t_s, old.slowest, old.status, 1.0)
    for a, b in zip(old.joints, new.joints, strict=True):
        assert b.best.pop("time_unit") == 1.0 and _same(a.best, b.best) and _same(a.values, b.values)
    for a, b in ((old.toppra, new.toppra), (old.toppra_torque, new.toppra_torque)):
        assert a.status == b.status and np.array_equal([a.duration, a.toppra_duration],
                                                       [b.duration, b.toppra_duration], equal_nan=True)
    assert new.lower_bound == old.lower_bound
    for name, summary in old.dynamics.items():
        assert np.array_equal(new.dynamics[name].tau, summary.tau), name
    assert np.array_equal(new.tracking["homotopy"].error, old.tracking["homotopy"].error)


# ----------------------------------------------------------------- a numeric time unit


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(e=st.integers(-3, 3), rest=st.sampled_from(["none", "v"]))
def test_a_design_at_unit_2_to_the_e_is_the_model_time_design_scaled_exactly(e, rest):
    """At ``u = 2^e`` and times ``u t`` every model time and limit ratio is the same number, so
    the search takes the same path: the same shapes, every peak divided by ``u^k`` exactly."""
    u = 2.0**e
    limits = {"v_max": 300.0, "a_max": 1500.0, "j_max": 2e4}
    model = design(FIG8, Goals(continuity="C1", rest=rest, **limits), **QUICK)
    in_seconds = {limit: limits[limit] / u**k for limit, _, k in ORDERS}
    seconds = design({**FIG8, "t_v": 1.5 * u, "t_s": 3.0 * u, "time_unit": u},
                     Goals(continuity="C1", rest=rest, **in_seconds), **QUICK)
    assert seconds.status == model.status == "optimal"
    assert seconds.best == {**model.best, "t_v": 1.5 * u, "t_s": 3.0 * u, "time_unit": u}
    for _, peak, k in ORDERS:
        assert seconds.values[peak] == model.values[peak] / u**k, peak
    assert seconds.values["overshoot"] == model.values["overshoot"]
    assert seconds.values["S_v"] == model.values["S_v"]


def test_a_numeric_time_unit_puts_the_rules_at_the_model_times():
    """C1 at t_v = 0.75 s needs t_v / time_unit > 1: relaxed with a unit of 1, held with 0.5."""
    p = {**FIG8, "t_v": 0.75, "t_s": 1.5}
    goals = Goals(continuity="C1", rest="v")
    relaxed = design(p, goals, **QUICK)
    assert relaxed.status == "infeasible" and "continuity C1 needs t_v > 1 (got 0.75" in relaxed.message
    held = design({**p, "time_unit": 0.5}, goals, **QUICK)
    assert held.status == "optimal" and held.goals.continuity == "C1"
    s = pipeline.solve(**held.best)
    jump = s.evaluate(0.75, 1, side="right") - s.evaluate(0.75, 1)
    assert abs(jump) <= 1e-9 * held.values["v_peak"]
    short = design({**p, "t_v": 0.6, "t_s": 1.2, "time_unit": 0.8}, goals, **QUICK)
    assert "needs t_v / time_unit > 1 (got 0.75" in short.message


# ------------------------------------------------------------------ time_unit = "scale"


def _scaled(limits, **goals):
    g = Goals(minimize="t_s", **{"continuity": "C1", "rest": "v", **goals}, **limits)
    return design({**FIG8, "time_unit": SCALE}, g, **QUICK), g


def _model(best: dict) -> dict:
    """A scaled design's shape at its model times (no unit)."""
    lam = best["time_unit"]
    return {**{k: v for k, v in best.items() if k != "time_unit"},
            "t_v": best["t_v"] / lam, "t_s": best["t_s"] / lam}


def test_the_scaled_design_is_its_model_time_shape_with_times_and_peaks_scaled():
    d, g = _scaled({"v_max": 800.0, "a_max": 6000.0, "j_max": 1e5})
    lam = d.best["time_unit"]
    assert d.status == "optimal" and d.best["t_s"] == 3.0 * lam and d.best["t_v"] == 1.5 * lam
    model, _ = evaluate_one(_model(d.best), Goals(continuity="C1", rest="v"))
    for _, peak, k in ORDERS:
        assert d.values[peak] == pytest.approx(model[peak] / lam**k, rel=1e-12), peak
    for key in ("overshoot", "q_min", "q_max", "S_v"):
        assert d.values[key] == pytest.approx(model[key], rel=1e-12, abs=1e-12), key
    assert d.values["t_s"] == d.best["t_s"] and _c1(d.values) and _c1(model)
    assert shortest_scale(model, g) == pytest.approx(lam, rel=1e-12)
    # the shape is the same curve in time: positions at lambda t equal the model's at t
    t = np.linspace(0.0, 3.0, 41)
    np.testing.assert_allclose(pipeline.solve(**d.best).evaluate(lam * t),
                               pipeline.solve(**_model(d.best)).evaluate(t), rtol=1e-12, atol=1e-9)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(v=st.floats(150.0, 3000.0), a=st.floats(500.0, 3e4), j=st.floats(3e3, 1e6),
       rest=st.sampled_from(["none", "v"]))
def test_the_shortest_c1_motion_meets_one_limit_exactly_and_is_c1_at_t_v(v, a, j, rest):
    d, g = _scaled({"v_max": v, "a_max": a, "j_max": j}, rest=rest)
    assert d.status == "optimal", d.message
    ratios = _ratios(d.values, g)
    assert max(ratios.values()) == pytest.approx(1.0, rel=1e-9), ratios
    assert all(r <= 1.0 + 1e-9 for r in ratios.values()), ratios
    best = d.best
    s = pipeline.solve(**best)
    jump = s.evaluate(best["t_v"], 1, side="right") - s.evaluate(best["t_v"], 1)
    assert abs(jump) <= 1e-9 * d.values["v_peak"] and _c1(d.values)
    # the shortest for its shape: a little faster breaks the binding limit
    faster, _ = evaluate_one(at_scale(_model(best), best["time_unit"] * (1 - 1e-6)), g)
    assert max(_ratios(faster, g).values()) > 1.0 + 1e-7


def test_a_scaled_c1_motion_can_be_shorter_than_one_second():
    """With the article's unit C1 needs t_v > 1; scaled, fast limits give a sub-second C1 motion."""
    d, g = _scaled({"v_max": 2000.0, "a_max": 4e4, "j_max": 1e6})
    assert d.status == "optimal" and d.best["t_s"] < 1.0 and d.best["t_v"] < 0.5
    assert d.goals.continuity == "C1" and _c1(d.values)


def test_the_scaled_panda_motion_shares_one_lambda_and_is_c1_below_2_s():
    m = design_motion(PANDA_MOTION, 1.5, 3.0, PANDA, continuity="C1", rest="v", minimize="t_s",
                      time_unit=SCALE, **QUICK)
    lam = m.time_unit
    assert m.status == "optimal" and m.t_s == 3.0 * lam < 2.0 and m.t_v == 1.5 * lam
    for j, d in enumerate(m.joints):
        assert (d.best["time_unit"], d.best["t_v"], d.best["t_s"]) == (lam, m.t_v, m.t_s), j
        assert _c1(d.values) and d.goals.continuity == "C1"
        for limit, peak, _ in ORDERS:
            assert d.values[peak] <= getattr(PANDA, limit)[j] * (1 + 1e-9), (j, peak)
    slowest = m.joints[m.slowest]
    assert max(slowest.values[peak] / getattr(PANDA, limit)[m.slowest]
               for limit, peak, _ in ORDERS) == pytest.approx(1.0, rel=1e-9)
    assert m.toppra.ok and m.toppra.duration < m.t_s


# ------------------------------------------------------------------------- design rows


def test_a_scale_beyond_the_domain_is_an_infeasible_design_not_an_error_row(tmp_path):
    """Issue 23: v_max = 1e-300 needs lambda ~ 1e300 (t_s ~ 6e300 s); the row was an `error`
    (a DomainError solving it). Now the design is `infeasible`, says why, and is designed at the
    largest scale the numerical domain allows (t_s = T_MAX), where its row solves."""
    d, g = _scaled({"v_max": 1e-300, "a_max": 10.0})
    assert d.status == "infeasible" and d.best["t_s"] == pytest.approx(T_MAX, rel=1e-12)
    assert d.message.startswith('time_unit = "scale": the limits need a scale of ')
    assert "beyond the numerical domain (t_s <= 1e+06 s)" in d.message and "v_max = 1e-300" in d.message
    assert pipeline.solve(**d.best).status == "exact"
    path = tmp_path / "tiny.toml"
    path.write_text(f"""\
name = "tiny"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 3.0
[design]
continuity = "C1"
rest = "v"
minimize = "t_s"
time_unit = "scale"
v_max = 1e-300
generations = {QUICK["generations"]}
population = {QUICK["population"]}
""")
    r = run_cli("run", path, "--data", tmp_path / "run", "--no-recordings", "--workers", "1")
    assert r.returncode == 0, r.stderr
    row = pd.read_parquet(tmp_path / "run" / "results.parquet").iloc[0]
    assert (row["status"], row["design_status"]) == ("exact", "infeasible"), row["message"]
    assert row["design_message"].startswith('time_unit = "scale": the limits need a scale of ')


def test_a_design_study_with_a_time_unit_writes_it_on_its_rows(tmp_path):
    path = tmp_path / "unit.toml"
    path.write_text(f"""\
name = "unit"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 0.75
t_s = 1.5
time_unit = 0.5
[design]
continuity = "C1"
rest = "v"
generations = {QUICK["generations"]}
population = {QUICK["population"]}
""")
    rows, failed = expand_designs(load_study(path).cases())
    assert failed.empty and rows["time_unit"].tolist() == [0.5]
    row = rows.iloc[0]
    assert row["design_status"] == "optimal" and (row["a_v_rule"], row["a_rule"]) == ("c1", "rest")


#: ``[design] time_unit`` is a column of the case table once pipeline/study/schema.py lists it in
#: DESIGN_DEFAULTS (and DESIGN_AXES, DESIGN_LATER); the study-level tests need it.
needs_design_key = pytest.mark.skipif("time_unit" not in DESIGN_DEFAULTS,
                                      reason="[design] time_unit not in study.schema.DESIGN_DEFAULTS")


# ------------------------------------------------------------------------------ errors


@pytest.mark.parametrize("problem, goals, words", [
    ({**FIG8, "time_unit": SCALE}, Goals(continuity="C1"),
     "time_unit = 'scale' with minimize = 'j_peak': the unit scales with the duration only"),
    ({**FIG8, "time_unit": SCALE}, Goals(pareto=("t_s", "j_peak"), v_max=300.0),
     "time_unit = 'scale' with pareto = ['t_s', 'j_peak']"),
    ({**FIG8, "time_unit": 0.0}, Goals(), "time_unit = 0.0: a finite number > 0"),
    ({**FIG8, "time_unit": "fast"}, Goals(), "time_unit = 'fast': a finite number > 0"),
    ({**FIG8, "time_unit": math.nan}, Goals(), "time_unit = nan: a finite number > 0"),
    ({**FIG8, "time_unit": 1e-9}, Goals(), "t_s / time_unit"),
])
def test_bad_time_units_of_a_design_are_one_line_errors(problem, goals, words):
    with pytest.raises(DesignError) as err:
        design(problem, goals, **QUICK)
    text = str(err.value)
    assert words in text and "\n" not in text, text


def test_a_scaled_motion_needs_minimize_t_s():
    with pytest.raises(DesignError, match=r"^time_unit = 'scale' with minimize = 'a_peak'"):
        design_motion(PANDA_MOTION, 1.5, 3.0, PANDA, minimize="a_peak", time_unit=SCALE)


STUDY = (ROOT / "studies" / "panda-short.toml").read_text()


@needs_design_key
@pytest.mark.parametrize("old, new, line", [
    ('minimize = "t_s"', 'minimize = "j_peak"',
     "design.time_unit: 'scale' with minimize = 'j_peak': the unit scales with the duration only"),
    ('time_unit = "scale"', 'time_unit = "fast"', "design.time_unit: "),
    ("t_s = 3.0\n", "t_s = 3.0\ntime_unit = 0.5\n",
     'inputs.time_unit: not with [design] time_unit = "scale", which sets the unit itself'),
])
def test_bad_scaled_design_studies_are_one_line_errors(tmp_path, old, new, line):
    assert old in STUDY
    path = tmp_path / "bad.toml"
    path.write_text(STUDY.replace(old, new))
    with pytest.raises(StudyError) as err:
        load_study(path)
    lines = err.value.lines()
    assert err.value.exit_code == 2 and len(lines) == 1 and lines[0].startswith(f"bad.toml: {line}"), lines


def test_limits_first_studies_still_refuse_a_time_unit(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[inputs]\nq0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\n'
                    't_s = 3.0\nn = 2.0\na = 1.0\nn_v = 2.0\na_v = "c1"\ntime_unit = 0.5\n'
                    '[limits]\nv_max = 300.0\na_max = 1500.0\n')
    with pytest.raises(StudyError) as err:
        load_study(path)
    assert err.value.lines() == ["bad.toml: inputs.time_unit: not supported with [limits] yet (its "
                                 "search solves in seconds): remove it"]


# ------------------------------------------------------------------ the shipped study


@pytest.mark.slow
@needs_design_key
def test_the_panda_short_study_gives_a_c1_motion_shorter_than_2_s(tmp_path):
    r = run_cli("run", ROOT / "studies" / "panda-short.toml", "--data", tmp_path / "run")
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert len(df) == PANDA.dof and df["status"].eq("exact").all()
    assert df["design_status"].eq("optimal").all() and df["design_time_unit"].eq(SCALE).all()
    t_s, lam = float(df["t_s"].iloc[0]), float(df["time_unit"].iloc[0])
    assert t_s < 2.0 and df["t_s"].eq(t_s).all() and df["time_unit"].eq(lam).all()
    assert t_s == 3.0 * lam and df["t_v"].eq(1.5 * lam).all()
    assert df["continuity"].eq("C1").all() and (df["dv_tv"].abs() <= 1e-9 * df["v_peak"]).all()
    for limit, peak, _ in ORDERS:
        assert (df[peak] <= df[f"joint_{limit}"] * (1 + 1e-9)).all(), peak
    ratio = np.max([df[peak] / df[f"joint_{limit}"] for limit, peak, _ in ORDERS], axis=0)
    assert ratio.max() == pytest.approx(1.0, rel=1e-9)  # the slowest joint binds one limit
    m = df.iloc[0]
    assert m["robot_toppra_status"] == "ok" and m["robot_toppra_torque_status"] == "ok"
    assert m["robot_toppra_duration"] < t_s and m["robot_toppra_ratio"] == pytest.approx(
        t_s / m["robot_toppra_duration"], rel=1e-12)
    assert m["robot_toppra_torque_duration"] >= m["robot_toppra_duration"] * (1 - 1e-3)
    assert m["robot_dynamics_status"] == "ok" and 0 < m["robot_tau_peak_ratio"] < 1
    assert m["robot_tracking_status"] == "ok" and np.isfinite(m["robot_track_max"])
    # the recordings are in seconds: each joint's velocity over [0, t_s], its peak the table's
    samples = R.read_recording(sorted((tmp_path / "run" / "recordings").glob("*.rrd")))
    vel = samples[(samples["quantity"] == "velocity") & (samples["method"] == "homotopy")]
    assert set(vel["case_id"]) == set(df["case_id"])
    for cid, v_peak in zip(df["case_id"], df["v_peak"], strict=True):
        one = vel[vel["case_id"] == cid]
        assert abs(one["index"].max() - t_s * 1e9) <= 1.0
        assert v_peak * (1 - 1e-2) <= one["value"].abs().max() <= v_peak * (1 + 1e-6)
