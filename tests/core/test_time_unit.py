"""The time unit (docs/model.md, "15. Time scale"): the model in tau = t / time_unit.

A time unit of 1 changes no bit of any result; a motion at times s t with time unit s is the unit
motion at t, positions equal and derivatives divided by s^k (bit for bit when s is a power of
two); C1 and C2 rules hold at via times below 1 s; bad units are one-line errors; a study with a
time-unit axis runs end to end through the CLI, its recordings in seconds."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pipeline import DomainError, solve, solve_batch
from pipeline.baselines.case import baseline_cases
from pipeline.baselines.columns import baseline_columns
from pipeline.core.domain import INPUTS, pole_bound
from pipeline.core.paths import case_path
from pipeline.recording.read import read_recording
from pipeline.study import StudyError, load_study, parse_study
from tests.support.runs import ROOT, run_cli
from tests.support.strategies import (
    bases,
    margins,
    point_cases,
    positions,
    resolvable,
    via_cases,
    zero_slope_bases,
)

#: Every field of a BatchSolution that holds numbers or statuses.
FIELDS = ("S_v", "zeta", "zeta_v", "r", "iterations", "status", "predicted", "miss", "allowed")
#: Result columns that measure wall time (never equal between two runs).
def timed(column: str) -> bool:
    """A result column that measures wall time (``solve_time``, ``<baseline>_solve_time``)."""
    return column == "solve_time" or column.endswith("_solve_time")


@st.composite
def multi_cases(draw, k=st.integers(2, 4)):
    """A case of ``k`` via points (solve()'s keyword arguments with sequences)."""
    k = draw(k)
    ts = draw(st.floats(0.5, 12.0))
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=k + 1, max_size=k + 1))
    times = ts * np.cumsum(gaps)[:-1] / sum(gaps)
    w = resolvable(*(draw(positions) for _ in range(k + 2)))
    return dict(q0=w[0], via=list(w[1:-1]), final=w[-1], t_v=[float(t) for t in times], t_s=ts,
                n=draw(bases), a=float(pole_bound(ts)) - draw(margins),
                n_v=[draw(bases) for _ in range(k)],
                a_v=[float(pole_bound(t)) - draw(margins) for t in times])


def batch(cases, **extra) -> dict:
    """Cases (dicts of equal kind) as solve_batch's inputs; point-to-point rows get NaN via inputs."""
    out = {key: np.array([c.get(key, math.nan) for c in cases], float) for key in INPUTS}
    out.update(extra)
    return out


def scaled(p: dict, s) -> dict:
    """The same cases with every time multiplied by ``s`` and the time unit ``s``."""
    t_v = np.asarray(p["t_v"], float)
    s = np.asarray(s, float)
    return {**p, "t_v": t_v * (s.reshape(-1, 1) if t_v.ndim == 2 and s.ndim else s),
            "t_s": p["t_s"] * s, "time_unit": np.broadcast_to(s, p["t_s"].shape).copy()}


def assert_identical(x, y):
    """Equal to the last bit (NaN equals NaN), dicts and lists element by element."""
    if isinstance(x, dict):
        assert x.keys() == y.keys()
        for k in x:
            assert_identical(x[k], y[k])
    elif isinstance(x, list | tuple):
        assert len(x) == len(y)
        for u, v in zip(x, y, strict=True):
            assert_identical(u, v)
    elif isinstance(x, pd.DataFrame) or isinstance(y, pd.DataFrame):
        pd.testing.assert_frame_equal(x, y, check_exact=True)
    elif x is None or y is None:
        assert x is y
    else:
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape
        if x.dtype == object or y.dtype == object:
            assert (x == y).all()
        else:
            assert np.array_equal(x, y, equal_nan=True)


def everything(b) -> dict:
    """Every number a solved batch gives: its fields, traces, metrics, profiles (both sides) and
    the paths the baselines take."""
    ok = b.status != "infeasible"
    t = np.linspace(0.0, 1.0, 41)[None, :] * b.inputs["t_s"][:, None]
    out = {f: getattr(b, f) for f in FIELDS}
    out["traces"] = b.traces
    out["metrics"] = b.subset(ok).metrics() if ok.any() else {}
    out["profiles"] = [b.profiles(t, side) for side in ("left", "right")]
    out["paths"] = [case_path(b, i) for i in np.flatnonzero(ok)[:5]]
    return out


# --- a time unit of 1 -----------------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.lists(st.one_of(via_cases(), point_cases()), min_size=1, max_size=6),
       st.sampled_from(["closed-form", "fixed-point"]), st.sampled_from(["scalar", "per case"]))
def test_a_time_unit_of_one_changes_no_bit_of_any_result(cases, method, form):
    p = batch(cases)
    one = 1.0 if form == "scalar" else np.ones(len(cases))
    plain = solve_batch(p, method=method, max_iter=3000)
    unit = solve_batch({**p, "time_unit": one}, method=method, max_iter=3000)
    assert_identical(everything(plain), everything(unit))


@settings(max_examples=15, deadline=None)
@given(st.lists(multi_cases(k=st.just(3)), min_size=1, max_size=4),
       st.sampled_from(["closed-form", "fixed-point"]))
def test_a_time_unit_of_one_changes_no_bit_of_k_via_points(cases, method):
    p = batch(cases)
    plain = solve_batch(p, method=method, max_iter=3000)
    unit = solve_batch({**p, "time_unit": np.ones(len(cases))}, method=method, max_iter=3000)
    assert_identical(everything(plain), everything(unit))


def test_the_paper_cases_and_their_baselines_are_bit_identical_with_a_time_unit_of_one():
    cases = load_study(ROOT / "studies" / "paper.toml").cases()
    on = {"williams": True, "optimal_path": True, "toppra_path": True, "ruckig": True}
    for _, group in cases.groupby("method", sort=False):
        group = group.reset_index(drop=True)
        p = {k: group[k].to_numpy(float) for k in INPUTS}
        got = []
        for extra in ({}, {"time_unit": np.ones(len(group))}):
            b = solve_batch({**p, **extra}, method=group["method"].iloc[0])
            m = b.metrics()
            cols, profiles = baseline_columns(baseline_cases(group, b, m, np.zeros(len(group), bool)),
                                              group, on, True)
            got.append((everything(b), {k: v for k, v in cols.items() if not timed(k)}, profiles))
        assert_identical(*got)


def test_a_study_without_a_time_unit_keeps_its_case_ids():
    """The ids of the shipped studies, hashed (computed before the time unit existed; the log
    axis of fig8-shape-map by the C library's pow, the same on every machine, see
    ``test_design.FIG8_MAP_IDS``)."""
    known = {"paper": "1cd2547eb042e09d", "fig8-shape-map": "20c33b0832542bb2",
             "limits": "0c7bfa4deb23761e", "multi-via": "045ee74c90b8c28b",
             "convergence": "6cfc59d8aa6cc13a"}
    for name, digest in known.items():
        ids = load_study(ROOT / "studies" / f"{name}.toml").cases()["case_id"].tolist()
        assert hashlib.sha256(",".join(ids).encode()).hexdigest()[:16] == digest, name


FIG8 = {"q0": 30.0, "via": 180.0, "final": 120.0, "t_v": 1.5, "t_s": 3.0, "n": 81.7467, "a": 2.4,
        "n_v": 1.91, "a_v": "c1"}


def test_a_time_unit_of_one_keeps_the_id_and_other_units_get_their_own():
    plain = parse_study({"name": "x", "inputs": FIG8}).cases()
    one = parse_study({"name": "x", "inputs": {**FIG8, "time_unit": 1.0}}).cases()
    assert plain["case_id"].tolist() == one["case_id"].tolist()
    assert (plain["time_unit"] == 1.0).all()
    axis = parse_study({"name": "x", "inputs": {**FIG8, "time_unit": [1.0, 0.5, 0.75]}}).cases()
    assert axis["case_id"].iloc[0] == plain["case_id"].iloc[0]
    assert axis["case_id"].nunique() == 3
    # the C1 rule is applied in model time: a_v depends on t_v / time_unit
    for u, a_v in zip(axis["time_unit"], axis["a_v"], strict=True):
        assert a_v == 1.5 / u - math.log(1.5 / u) / math.log(1.91)


# --- a motion at another time scale ---------------------------------------------------------

POWERS = {"jerk_cost": -5, "t_": 1, "v_": -1, "dv_": -1, "a_": -2, "da_": -2, "j_": -3, "jerk_": -3,
          "dj_": -3}


def power(name: str) -> int:
    """How a metric scales with the time unit (times: 1, the k-th derivative: -k, the integral
    of j^2 dt: -5, else 0)."""
    return next((p for prefix, p in POWERS.items() if name.startswith(prefix)), 0)


def rescaled(m: dict, s) -> dict:
    """The unit motion's metrics as those of the motion at times ``s t``."""
    out = {}
    for name, v in m.items():
        p = power(name)
        sv = np.asarray(s, float).reshape((-1,) + (1,) * (np.ndim(v) - 1))
        out[name] = v if p == 0 else v * sv if p > 0 else v / sv ** -p
    return out


@settings(max_examples=30, deadline=None)
@given(st.lists(st.one_of(via_cases(), point_cases()), min_size=1, max_size=5),
       st.lists(st.integers(-12, 12), min_size=5, max_size=5),
       st.sampled_from(["closed-form", "fixed-point"]))
def test_a_motion_at_times_s_t_is_the_unit_motion_scaled_bit_for_bit_for_powers_of_two(cases, j, method):
    p = batch(cases)
    s = np.ldexp(1.0, np.array(j[:len(cases)]))  # 2**j: t s / s == t exactly
    unit = solve_batch(p, method=method, max_iter=3000)
    fast = solve_batch(scaled(p, s), method=method, max_iter=3000)
    for f in FIELDS:
        assert_identical(getattr(unit, f), getattr(fast, f))
    assert_identical(unit.traces, fast.traces)
    t = np.linspace(0.0, 1.0, 41)[None, :] * p["t_s"][:, None]
    for side in ("left", "right"):
        Y1, Ys = unit.profiles(t, side), fast.profiles(t * s[:, None], side)
        assert_identical(Ys, Y1 / s[None, :, None] ** np.arange(4)[:, None, None])
    ok = unit.status != "infeasible"
    if ok.any():
        assert_identical(fast.subset(ok).metrics(), rescaled(unit.subset(ok).metrics(), s[ok]))
    for i in np.flatnonzero(ok)[:3]:  # what the path baselines see: the same path q(s), dq/ds
        for a, b in zip(case_path(fast, i), case_path(unit, i), strict=True):
            # dq/ds = t_s dq/dt: (x / 2**j) * 2**j is x exactly, except where dq/dt = dq/ds /
            # t_s, divided by 2**j (|j| <= 12), is subnormal: there it may lose its last bits,
            # below 2**-1061 t_s
            normal = np.abs(b) >= np.finfo(float).tiny * 2.0 ** 13 * max(1.0, p["t_s"][i])
            assert_identical(a[normal], b[normal])
            assert np.all(np.abs(a[~normal] - b[~normal]) <= np.finfo(float).tiny)


@settings(max_examples=40, deadline=None)
@given(via_cases(), st.floats(math.log(1e-3), math.log(1e3)).map(math.exp))
def test_a_motion_at_times_s_t_is_the_unit_motion_scaled_for_any_s(case, s):
    unit = solve(**case)
    fast = solve(**{**case, "t_v": case["t_v"] * s, "t_s": case["t_s"] * s}, time_unit=s)
    assume(abs(1.0 - unit.r) > 1e-3)  # S_v = (via - r final) / (1 - r) amplifies ulps of r
    np.testing.assert_allclose([fast.S_v, fast.r, fast.zeta, fast.zeta_v],
                               [unit.S_v, unit.r, unit.zeta, unit.zeta_v], rtol=1e-9)
    t = np.linspace(0.0, case["t_s"], 61)
    # not at t_v itself, where a derivative may jump: t s rounded can fall on its other side
    # (a random draw: t_v = 0.95 - 2 ulp, t = 0.95, s = e^3, the velocity 0.078 against 1.047)
    t = t[np.abs(t - case["t_v"]) > 1e-12 * case["t_s"]]
    Y1, Ys = unit.profile(t), fast.profile(t * s)
    for k in range(4):
        expect = Y1[k] / s ** k
        np.testing.assert_allclose(Ys[k], expect, rtol=1e-7, atol=1e-7 * np.abs(expect).max())
    p = batch([case])
    m1 = solve_batch(p).metrics()
    ms = solve_batch(scaled(p, s)).metrics()
    want = rescaled(m1, s)
    peak = {"q": max(abs(want["q_max"][0]), abs(want["q_min"][0])), "v": want["v_peak"][0],
            "a": want["a_peak"][0], "j": want["j_peak"][0]}
    for name in ("q_max", "q_min", "overshoot", "v_peak", "a_peak", "j_peak", "v_peak_1",
                 "a_peak_2", "jerk_max", "jerk_min", "dv_tv", "da_tv", "dj_tv", "v_end", "a_end"):
        of = "q" if name[0] in "qo" else name[1] if name[0] == "d" else name[0]
        np.testing.assert_allclose(ms[name], want[name], rtol=1e-6, atol=1e-7 * peak[of],
                                   err_msg=name)


@settings(max_examples=15, deadline=None)
@given(st.lists(multi_cases(), min_size=1, max_size=3), st.integers(-8, 8))
def test_k_via_points_at_another_time_scale_are_the_unit_motion_scaled(cases, j):
    ks = {len(c["via"]) for c in cases}
    assume(len(ks) == 1)
    p = batch(cases)
    s = math.ldexp(1.0, j)
    unit, fast = solve_batch(p), solve_batch(scaled(p, s))
    for f in FIELDS:
        assert_identical(getattr(unit, f), getattr(fast, f))
    ok = unit.status != "infeasible"
    if ok.any():
        m1, ms = unit.subset(ok).metrics(), fast.subset(ok).metrics()
        assert_identical(ms, rescaled(m1, np.full(ok.sum(), s)))
        assert ms["v_peak_seg"].shape[1] == next(iter(ks)) + 1


def test_a_time_unit_scales_the_solution_of_solve_and_its_evaluation():
    one = solve(30, 180, 120, 1.5, 3.0, 81.7467, 2.4, 1.91, 0.8734)
    tenth = solve(30, 180, 120, 0.15, 0.3, 81.7467, 2.4, 1.91, 0.8734, time_unit=0.1)
    assert tenth.time_unit == 0.1 and (tenth.t_v, tenth.t_s) == (0.15, 0.3)
    assert tenth.S_v == pytest.approx(one.S_v, rel=1e-12)
    assert tenth.evaluate(0.15) == pytest.approx(180.0, abs=1e-9)
    assert tenth.evaluate(0.3, derivative=1) == pytest.approx(one.evaluate(3.0, derivative=1) * 10,
                                                               rel=1e-9)
    m = solve(30, [180.0, 150.0], 120, [0.1, 0.2], 0.3, 5.0, 1.5, 5.0, 0.5, time_unit=0.1)
    assert m.evaluate(np.array([0.1, 0.2, 0.3])) == pytest.approx([180.0, 150.0, 120.0], abs=1e-9)


# --- C1 and C2 below one second ---------------------------------------------------------------

@st.composite
def short_c1_cases(draw):
    """A motion with t_v < 1 s, a model via time T > 1 (the time unit t_v / T) and a base the
    zero-slope rule admits there."""
    t_v = draw(st.floats(1e-3, 0.99))
    T = draw(st.floats(1.05, 4.0))
    ratio = draw(st.floats(1.2, 3.0))
    return dict(q0=draw(positions), via=draw(positions), final=draw(positions), t_v=t_v,
                t_s=t_v * ratio, n=draw(bases), n_rest=draw(zero_slope_bases(T * ratio)),
                n_v=draw(zero_slope_bases(T)), T=T)


@settings(max_examples=40, deadline=None)
@given(short_c1_cases(), st.sampled_from(["c1", "c2"]), st.sampled_from([0.5, "rest"]))
def test_c1_and_c2_via_points_below_one_second_hold_with_a_time_unit_below_t_v(c, rule, a):
    w = resolvable(c["q0"], c["via"], c["final"])
    assume(w[1] != w[0] and w[2] != w[1])
    n_v = "c2" if rule == "c2" else c["n_v"]
    assume(rule != "c2" or c["T"] > 1.01)
    args = dict(q0=w[0], via=w[1], final=w[2], t_v=c["t_v"], t_s=c["t_s"],
                n=c["n_rest"] if a == "rest" else c["n"], n_v=n_v, a_v=rule)
    args["a"] = a if a == "rest" else float(pole_bound(c["t_s"] / (c["t_v"] / c["T"]))) - a
    with pytest.raises(DomainError) as err:  # in seconds the rule cannot hold: t_v < 1
        solve(**args)
    assert err.value.parameter in ("a_v", "a", "t_v")
    u = c["t_v"] / c["T"]
    sol = solve(**args, time_unit=u)
    assert sol.status == "exact"
    left, right = sol.profile(c["t_v"]), sol.profile(c["t_v"], side="right")
    t = np.linspace(0.0, c["t_s"], 201)
    Y = sol.profile(t)
    for k in (1, 2) if rule == "c2" else (1,):
        assert abs(right[k] - left[k]) <= 1e-8 * np.abs(Y[k]).max(), k
    m = solve_batch(batch([dict(args, n=sol.n, a=sol.a, n_v=sol.n_v, a_v=sol.a_v)], time_unit=u))
    # C1 by the rule (C2 where the curvature happens to match too), C2 by the C2 rule
    assert m.metrics()["continuity"][0] in (("C2",) if rule == "c2" else ("C1", "C2"))
    if a == "rest":
        assert abs(sol.evaluate(c["t_s"], derivative=1)) <= 1e-8 * np.abs(Y[1]).max()


def test_the_time_unit_of_a_rule_sits_in_the_pole_bound_message():
    with pytest.raises(DomainError, match=r"the pole bound for t_s / time_unit = 2\.4"):
        solve(30, 180, 120, 0.6, 1.2, 2.0, 2.2, 1.9, 0.5, time_unit=0.5)


# --- errors -----------------------------------------------------------------------------------

@pytest.mark.parametrize("unit", [0.0, -1.0, math.nan, math.inf, -math.inf, True, "1"])
def test_a_bad_time_unit_is_a_domain_error_naming_it(unit):
    with pytest.raises(DomainError) as err:
        solve(30, 180, 120, 1.5, 3.0, 2.0, 0.5, 1.9, 0.5, time_unit=unit)
    assert err.value.parameter == "time_unit" and "\n" not in str(err.value)
    if not isinstance(unit, str | bool):  # a batch takes arrays of floats
        with pytest.raises(DomainError, match="time_unit"):
            solve_batch(batch([dict(q0=30, via=180, final=120, t_v=1.5, t_s=3.0, n=2.0, a=0.5,
                                    n_v=1.9, a_v=0.5)] * 2, time_unit=[1.0, float(unit)]))


STUDY = """\
name = "time-unit"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
n = 2.0
a = "rest"
n_v = 1.91
a_v = "c1"
[zip.scale]
t_v = [1.5, 0.75, 0.15]
t_s = [3.0, 1.5, 0.3]
time_unit = [1.0, 0.5, 0.1]
[sampling]
samples = 41
[baselines]
williams = true
optimal_path = true
toppra_path = true
ruckig = true
"""


BAD = [
    (("time_unit = [1.0, 0.5, 0.1]", "time_unit = [1.0, 0.0, 0.1]"),
     "zip.scale.time_unit: time_unit = 0.0 is outside the domain: a finite number > 0"),
    (("time_unit = [1.0, 0.5, 0.1]", "time_unit = [1.0, -0.5, nan]"),
     "zip.scale.time_unit: time_unit = -0.5 is outside the domain"),
    (("time_unit = [1.0, 0.5, 0.1]", "time_unit = [inf, 0.5, 0.1]"),
     "zip.scale.time_unit: time_unit = inf is outside the domain"),
    (("time_unit = [1.0, 0.5, 0.1]", 'time_unit = [1.0, "fast", 0.1]'),
     'zip.scale.time_unit[1]: expected a number, got a string ("fast")'),
    (("time_unit = [1.0, 0.5, 0.1]", "time_unit = [1.0, 1.0, 0.1]"),
     'inputs.a_v: rule "c1" gives a_v = 1.19457 at or above the pole bound 0.75 for t_v = 0.75'),
    (("[sampling]", "[limits]\nv_max = 1000.0\na_max = 10000.0\n[sampling]"),
     "zip.scale.time_unit: not supported with [limits] yet"),
]


def bad_study(tmp_path, change):
    assert change[0] in STUDY
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.replace(*change))
    return bad


@pytest.mark.parametrize("change, where", BAD)
def test_bad_time_units_are_one_line_study_errors(tmp_path, change, where):
    with pytest.raises(StudyError) as err:
        load_study(bad_study(tmp_path, change))
    assert err.value.exit_code == 2
    lines = err.value.lines()
    assert len(lines) == 1 and lines[0].startswith(f"bad.toml: {where}"), lines


@pytest.mark.parametrize("change, where", [BAD[1], BAD[5]])
def test_bad_time_units_are_one_line_errors_through_the_cli_with_exit_2(tmp_path, change, where):
    run = run_cli("run", str(bad_study(tmp_path, change)), "--dry-run")
    assert run.returncode == 2, run.stdout
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bad.toml: {where}"), run.stderr


# --- end to end -------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_study_with_a_time_unit_axis_runs_end_to_end_in_seconds(tmp_path):
    study = tmp_path / "time-unit.toml"
    study.write_text(STUDY)
    out = tmp_path / "data" / "time-unit"
    run = run_cli("run", str(study), "--data", str(out), "--workers", "1")
    assert run.returncode == 0, run.stderr
    rows = pd.read_parquet(out / "results.parquet")
    assert (rows["status"] == "exact").all() and rows["time_unit"].tolist() == [1.0, 0.5, 0.1]
    assert (rows["continuity"] == "C1").all()
    u = rows["time_unit"].to_numpy()
    one = rows.iloc[0]
    # the same motion at three time scales: the shape is the same, the peaks scale with 1/u^k
    np.testing.assert_allclose(rows["S_v"], one["S_v"], rtol=1e-12)
    for name, k in (("v_peak", 1), ("a_peak", 2), ("j_peak", 3)):
        np.testing.assert_allclose(rows[name] * u ** k, one[name], rtol=1e-9)
    np.testing.assert_allclose(rows["t_q_max"] / u, one["t_q_max"], rtol=1e-9)
    # the baselines see the motion in seconds: every ratio t_s / T is the same at every scale
    for b in ("williams", "optimal_path", "toppra_path", "ruckig"):
        assert (rows[f"{b}_status"] == "ok").all(), b
        np.testing.assert_allclose(rows[f"{b}_ratio"], one[f"{b}_ratio"], rtol=1e-6, err_msg=b)
        np.testing.assert_allclose(rows[f"{b}_duration"] / u, one[f"{b}_duration"], rtol=1e-6)
    # the unit case is the case of the same study without a time unit
    plain = parse_study({"name": "x", "inputs": {**FIG8, "a_v": "c1", "n": 2.0, "a": "rest"},
                         "sampling": {"samples": 41}})
    assert plain.cases()["case_id"].iloc[0] == one["case_id"]
    # the recordings hold the profiles in seconds
    rec = read_recording(sorted((out / "recordings").glob("*.rrd")))
    rec = rec[(rec["method"] == "homotopy") & (rec["quantity"] == "velocity")]
    series = {cid: g for cid, g in rec.groupby("case_id")}
    base = series[one["case_id"]]
    for cid, unit in zip(rows["case_id"], u, strict=True):
        g = series[cid]
        assert g["index"].max() == pytest.approx(rows.loc[rows["case_id"] == cid, "t_s"].iloc[0] * 1e9,
                                                 abs=1)
        np.testing.assert_allclose(g["index"].to_numpy(), base["index"].to_numpy() * unit, atol=2)
        np.testing.assert_allclose(g["value"].to_numpy() * unit, base["value"].to_numpy(),
                                   rtol=1e-6, atol=1e-6 * base["value"].abs().max())
    report = run_cli("report", "time-unit", "--data", str(out), "--out", str(tmp_path / "reports"))
    assert report.returncode == 0, report.stderr


@pytest.mark.slow
def test_the_paper_study_with_a_time_unit_of_one_writes_the_same_results(tmp_path):
    text = (ROOT / "studies" / "paper.toml").read_text()
    assert "[inputs]\nt_s = 3.0\n" in text
    frames = []
    for name, body in (("plain", text), ("unit", text.replace("[inputs]\nt_s = 3.0\n",
                                                                "[inputs]\nt_s = 3.0\ntime_unit = 1.0\n"))):
        study = tmp_path / f"{name}.toml"
        study.write_text(body)
        run = run_cli("run", str(study), "--data", str(tmp_path / name), "--no-recordings")
        assert run.returncode == 0, run.stderr
        rows = pd.read_parquet(tmp_path / name / "results.parquet")
        frames.append(rows.drop(columns=[c for c in rows if timed(c)]))
    pd.testing.assert_frame_equal(*frames, check_exact=True)
