"""Designs and robot motions through k via points (pipeline.design with via sequences, robot studies
with several via poses): per-via goals hold at every t_i, k = 1 is the one-via code path, one-line
errors.

Real searches with small budgets, real CLI runs read back from their parquet; every claim is
checked by solving the returned inputs independently (pipeline.solve).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pipeline
from pipeline.design import Goals, design, design_motion, pareto_front
from pipeline.design.evaluation import evaluate_one, violation
from pipeline.errors import DesignError
from pipeline.robot.robots import load_robot
from pipeline.study import StudyError, parse_study
from tests.support.runs import run_cli

FAST = dict(population=6, generations=8)
PICK = dict(q0=0.0, via=[40.0, 100.0, 80.0], final=20.0, t_v=[1.2, 2.4, 3.6], t_s=4.8)
PANDA = {"q0": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
         "via": [[0.3, -0.5, 0.2, -2.0, 0.1, 1.7, 1.0], [0.7, -0.1, 0.4, -1.7, 0.0, 2.0, 0.9]],
         "final": [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]}
LINE = r"^study\.toml: [A-Za-z0-9_.\[\]-]+: [^\n]+$"


def jumps(best: dict, order: int) -> np.ndarray:
    """Right minus left limit of derivative ``order`` at every via time, solved independently."""
    s = pipeline.solve(**best)
    t = np.asarray(best["t_v"], float)
    return s.evaluate(t, derivative=order, side="right") - s.evaluate(t, derivative=order)


def passes(best: dict) -> float:
    """Largest miss of the via points (left limit at each t_j) of the solved inputs."""
    s = pipeline.solve(**best)
    return float(np.max(np.abs(s.evaluate(np.asarray(best["t_v"], float)) - best["via"])))


# --- k = 1: the one-via code path ------------------------------------------------------------

#: Designs of main's code path before k via points (commit 4dc24f2).  Bit for bit on the machine
#: that made them only: numpy's exp and log differ in the last bit on AVX-512 machines, and the
#: kernel's exponential is its own since the 2026-12-23 session.  Elsewhere a search reaches the
#: same objective (to ~1e-16), on a flat optimum at other shapes (the C0 design's a_v, a).
PINNED = [
    (dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0),
     Goals(continuity="C0", no_overshoot=True),
     dict(n_v=20.085536204133515, a_v=-13.940844509229283, n=9999.99999999999,
          a=-0.41311542222609665)),
    (dict(q0=10.0, via=25.0, final=62.0, t_v=2.6, t_s=3.0), Goals(continuity="C1", minimize="a_peak"),
     dict(n_v=1.5029000503742176, a_v=0.25459155734746197, n=49.57306507880292,
          a=1.973505072425206)),
]


@pytest.mark.parametrize("problem, goals, shapes", PINNED)
def test_one_via_point_designs_match_main_s_and_sequences_of_one_bit_for_bit(problem, goals,
                                                                             shapes):
    d = design(problem, goals, generations=30)
    pinned, G = evaluate_one({**problem, **shapes}, goals)
    assert d.status == "optimal" and violation(G[None, :])[0] == 0
    assert d.values[goals.minimize] == pytest.approx(pinned[goals.minimize], rel=1e-9)
    # a sequence of one takes the one-via compiled pass (design.evaluation._compiled): the same
    # code, so the same search to the bit on any CPU
    seq = design({**problem, "via": [problem["via"]], "t_v": [problem["t_v"]]}, goals,
                 generations=30)
    assert seq.best == d.best and seq.values.keys() == d.values.keys()
    assert all(seq.values[k] == d.values[k] or math.isnan(d.values[k]) for k in d.values)
    assert seq.evaluations == d.evaluations


def test_a_via_points_study_of_one_via_point_designs_as_the_one_via_study():
    from pipeline.run.cases import solve_chunk
    goals = {"continuity": "C1", "rest": "v", "generations": 5, "population": 5}
    one = {"name": "a", "inputs": dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0),
           "design": goals}
    seq = {"name": "a", "inputs": dict(q0=30.0, final=120.0, t_s=3.0),
           "via_points": {"via": [180.0], "t_v": [1.5]}, "design": goals}
    a = solve_chunk(parse_study(one).cases(), kind="design").iloc[0]
    b = solve_chunk(parse_study(seq).cases(), kind="design").iloc[0]
    assert [a[k] for k in ("n", "a", "n_v", "a_v", "j_peak")] == \
        [b[k] for k in ("n", "a", "n_v_0", "a_v_0", "j_peak")]
    assert (b["a_v_rule"], b["a_rule"], b["continuity_0"]) == ("c1", "rest", "C1")


# --- k via points: goals per via point -------------------------------------------------------

@st.composite
def problems(draw):
    """k = 2 or 3 via points at times > 1.1 (the C1 rule needs t_j > 1), moves >= 5."""
    k = draw(st.integers(2, 3))
    gaps = [draw(st.floats(0.5, 1.5)) for _ in range(k + 1)]
    times = np.cumsum([1.1] + gaps).tolist()
    pos = [draw(st.floats(-100.0, 100.0)) for _ in range(k + 2)]
    pos = [pos[0]] + [p + (5.0 if abs(p - q) < 5.0 else 0.0) for q, p in zip(pos[:-1], pos[1:], strict=True)]
    return dict(q0=pos[0], via=pos[1:-1], final=pos[-1], t_v=times[:k], t_s=times[k + 1])


@settings(max_examples=6, deadline=None)
@given(problems(), st.sampled_from(["C1", "C2"]))
def test_a_continuity_goal_holds_at_every_via_time_of_the_design_found(p, continuity):
    d = design(p, Goals(continuity=continuity, rest="v"), **FAST)
    assert d.status == "optimal", d.message
    assert len(d.best["n_v"]) == len(d.best["a_v"]) == len(p["via"])
    assert passes(d.best) <= 1e-9 * max(map(abs, [p["q0"], p["final"], *p["via"]]))
    v_peak, a_peak = d.values["v_peak"], d.values["a_peak"]
    assert np.all(np.abs(jumps(d.best, 1)) <= 1e-7 * v_peak)
    if continuity == "C2":
        assert np.all(np.abs(jumps(d.best, 2)) <= 1e-6 * a_peak)
    s = pipeline.solve(**d.best)
    assert abs(s.evaluate(np.array([p["t_s"]]), derivative=1)[0]) <= 1e-9 * v_peak  # rest "v"


def test_every_term_s_shape_is_searched_and_c0_finds_lower_peak_jerk_than_c1():
    c0 = design(PICK, Goals(continuity="C0"), **FAST)
    c1 = design(PICK, Goals(continuity="C1"), **FAST)
    assert c0.status == c1.status == "optimal"
    assert len(set(c0.best["n_v"])) == 3 and len(set(c0.best["a_v"])) == 3  # 8 free coordinates
    assert c0.values["j_peak"] < c1.values["j_peak"]
    assert np.all(np.abs(jumps(c1.best, 1)) <= 1e-7 * c1.values["v_peak"])
    assert np.any(np.abs(jumps(c0.best, 1)) > 1e-3 * c0.values["v_peak"])  # C0: a free kink


def test_continuity_per_via_point_and_a_rule_that_cannot_hold_at_one_via_time():
    d = design(PICK, Goals(continuity=("C1", "C0", "C1")), **FAST)
    dv = np.abs(jumps(d.best, 1))
    assert d.status == "optimal" and dv[0] <= 1e-7 * d.values["v_peak"] >= dv[2] / 1e-7
    early = design({**PICK, "t_v": [0.8, 2.4, 3.6]}, Goals(continuity="C1"), **FAST)
    assert early.status == "infeasible"
    assert "C1 at t_v[0] needs t_v[0] > 1 (got 0.8" in early.message
    assert early.goals.continuity == ("C0", "C1", "C1")
    dv = np.abs(jumps(early.best, 1))
    assert np.all(dv[1:] <= 1e-7 * early.values["v_peak"])


def test_a_front_through_two_via_points_is_feasible_and_each_point_passes_them():
    p = dict(q0=0.0, via=[100.0, 80.0], final=20.0, t_v=[1.6, 2.4], t_s=3.2)
    f = pareto_front(p, Goals(continuity="C1", pareto=("overshoot", "j_peak")), size=12,
                     generations=10)
    assert f.status == "optimal" and len(f.front) >= 2
    assert {"via_0", "via_1", "n_v_1", "a_v_1"} <= set(f.front.columns)
    assert f.front["overshoot"].is_monotonic_increasing
    assert f.best["via"] == [100.0, 80.0] and len(f.best["a_v"]) == 2
    for rec in f.front.to_dict("records"):
        best = {**p, "n": rec["n"], "a": rec["a"], "n_v": [rec["n_v_0"], rec["n_v_1"]],
                "a_v": [rec["a_v_0"], rec["a_v_1"]]}
        assert np.all(np.abs(jumps(best, 1)) <= 1e-7 * rec["v_peak"])


def test_a_motion_through_two_via_poses_passes_every_joint_s_via_angles():
    m = design_motion(PANDA, [1.2, 2.4], 3.6, load_robot("panda"), continuity="C1", rest="v",
                      **FAST)
    assert m.status == "optimal", m.message
    assert np.array_equal(m.t_v, [1.2, 2.4]) and m.t_s == 3.6
    via = np.array(PANDA["via"])
    for j, d in enumerate(m.joints):
        assert np.max(np.abs(pipeline.solve(**d.best).evaluate(np.array([1.2, 2.4])) - via[:, j])) \
            <= 1e-12
        assert np.all(np.abs(jumps(d.best, 1)) <= 1e-7 * d.values["v_peak"])
    assert m.toppra.ok and m.ruckig.status == "ok" and np.isfinite(m.ruckig.duration)
    assert {"homotopy", "williams"} <= set(m.dynamics)  # Williams' degree 5 + k per joint


# --- bad input: one line ---------------------------------------------------------------------

@pytest.mark.parametrize("change, words", [
    (dict(t_v=[1.2, 2.4]), ["t_v", "one time per via point", "via has 3", "t_v 2"]),
    (dict(t_v=[1.2, 3.6, 2.4]), ["t_v[2] = 2.4", "0 < t_v[0] < t_v[1]"]),
    (dict(t_v=[1.2, 2.4, 4.8]), ["t_v[2] = 4.8", "t_s = 4.8"]),
    (dict(via=[40.0, float("nan"), 80.0]), ["via[1] = nan", "finite"]),
    (dict(via=[]), ["via = []", "at least one"]),
])
def test_bad_multi_via_problems_are_one_line_design_errors(change, words):
    with pytest.raises(DesignError) as info:
        design({**PICK, **change}, Goals(), **FAST)
    line = str(info.value)
    assert "\n" not in line and all(w in line for w in words), line


def test_a_continuity_tuple_of_the_wrong_length_is_one_line():
    with pytest.raises(DesignError, match=r"^continuity = \('C1', 'C1'\): one class for every "
                                          r"via point or one per via point \(3\)$"):
        design(PICK, Goals(continuity=("C1", "C1")), **FAST)
    with pytest.raises(DesignError, match="continuity"):
        Goals(continuity=("C1", "C3"))


def multi_design_study() -> dict:
    return {"name": "d", "inputs": {"q0": 0.0, "final": 20.0, "t_s": 4.8},
            "via_points": {"via": [40.0, 100.0, 80.0], "t_v": [1.2, 2.4, 3.6]},
            "design": {"continuity": "C1", "generations": 5, "population": 5}}


def panda_study() -> dict:
    return {"name": "r", "robot": "panda", "inputs": {"t_s": 3.6},
            "via_points": {"t_v": [1.2, 2.4]}, "joints": json.loads(json.dumps(PANDA)),
            "design": {"continuity": "C1", "rest": "v", "generations": 5, "population": 5}}


def problems_of(data) -> list[str]:
    with pytest.raises(StudyError) as info:
        parse_study(data)
    for line in info.value.problems:
        assert re.match(LINE, line), line
    return info.value.problems


def test_multi_via_design_and_robot_studies_expand_with_flat_via_columns():
    c = parse_study(multi_design_study()).cases()
    assert c[["via_0", "via_2", "t_v_1"]].iloc[0].tolist() == [40.0, 80.0, 2.4]
    assert c[["n_v_0", "a_v_2", "via"]].isna().all(axis=None)  # designed; one-via columns unused
    s = parse_study(panda_study())
    c = s.cases()
    assert s.kind == "robot" and c[["t_v_0", "t_v_1"]].iloc[0].tolist() == [1.2, 2.4]
    assert json.loads(c["joints"].iloc[0])["via"] == PANDA["via"]


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["joints"].update(via=PANDA["via"][:1]), "joints.via",
     ["expected 2 poses", "via_points.t_v", "a list of 1"]),
    (lambda d: d["joints"].update(via=PANDA["via"][0]), "joints.via",
     ["expected 2 poses", "a list of 7 numbers"]),
    (lambda d: d["joints"]["via"][1].pop(), "joints.via[1]", ["7 positions", "of 6"]),
    (lambda d: d["joints"]["via"][1].__setitem__(3, 0.5), "joints.via[1]", ["panda_joint4", "0.5"]),
    (lambda d: d["via_points"].update(t_v=[2.4, 1.2]), "via_points.t_v[1]", ["t_v[1]"]),
    (lambda d: d["via_points"].update(via=[0.1, 0.2]), "via_points.via[0]", ["per joint in [joints]"]),
    (lambda d: d["via_points"].update(a_v=0.0), "via_points.a_v", ["designed per joint"]),
])
def test_bad_robot_studies_with_via_poses_are_one_line(change, key, words):
    d = panda_study()
    change(d)
    lines = problems_of(d)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"study.toml: {key}: "), lines
    assert all(w in lines[0] for w in words), lines


def test_via_poses_without_their_times_say_where_the_times_go():
    d = panda_study()
    d.pop("via_points")
    lines = problems_of(d)
    assert ("study.toml: joints.via: several via poses need their times: give [via_points] t_v = "
            "[...] (one time per pose)") in lines, lines


def test_bad_multi_via_design_studies_are_one_line():
    d = multi_design_study()
    d["via_points"]["t_v"] = [1.2, 2.4]
    assert problems_of(d) == ["study.toml: via_points.t_v: 2 entries but via has 3: give one entry "
                              "per via point"]
    d = multi_design_study()
    d["inputs"].update(n=3.0, a=0.0)  # a reference needs every shape
    lines = problems_of(d)
    assert len(lines) == 1 and "give all of n, a, n_v, a_v or none" in lines[0], lines


# --- end to end: the CLI, read back from the parquet -----------------------------------------

STUDY = """\
name = "mvd"
[inputs]
q0 = 0.0
final = 20.0
t_s = 4.8
n = 3.0
a = "rest"
[via_points]
via = [40.0, 100.0, 80.0]
t_v = [1.2, 2.4, 3.6]
n_v = 3.0
a_v = "c1"
[design]
continuity = ["C1", "C2"]
rest = "v"
population = 6
generations = 8
"""


@pytest.mark.slow
def test_a_design_study_through_three_via_points_meets_its_goals_at_every_t_i(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)
    out = run_cli("run", tmp_path / "s.toml", "--data", tmp_path / "d", "--no-recordings")
    assert out.returncode == 0, out.stderr
    rows = pd.read_parquet(tmp_path / "d" / "results.parquet")
    assert set(rows["role"]) == {"reference", "design"} and (rows["status"] == "exact").all()
    for _, r in rows.iterrows():
        want = "C1" if r["role"] == "reference" else r["design_continuity"]
        assert [r[f"continuity_{j}"] for j in range(3)] == [want] * 3
        best = {k: r[k] for k in ("q0", "final", "t_s", "n", "a")}
        best.update({k: [r[f"{k}_{j}"] for j in range(3)] for k in ("via", "t_v", "n_v", "a_v")})
        assert passes(best) <= 1e-9 * 100
        assert np.all(np.abs(jumps(best, 1)) <= 1e-7 * r["v_peak"])
        assert [r[f"dv_tv_{j}"] for j in range(3)] == pytest.approx(jumps(best, 1), abs=1e-9)
        assert abs(r["v_end"]) <= 1e-9 * r["v_peak"]
    design_rows = rows[rows["role"] == "design"].set_index("design_continuity")
    assert design_rows.loc["C1", "a_v_rule"] == "c1,c1,c1" and design_rows.loc["C1", "a_rule"] == "rest"
    assert design_rows.loc["C2", "n_v_rule"] == "c2,c2,c2"
    assert (design_rows["design_status"] == "optimal").all()
    ref = rows[rows["role"] == "reference"]
    assert (design_rows.loc["C1", "j_peak"] < ref["j_peak"]).all()  # the search beats the given bases


@pytest.mark.slow
def test_a_robot_study_through_two_via_poses_passes_every_joint_s_via_angles(tmp_path):
    text = "\n".join([
        'name = "pmv"', 'robot = "panda"', "[inputs]", "t_s = 3.6", "[via_points]",
        "t_v = [1.2, 2.4]", "[joints]", *(f"{k} = {json.dumps(v)}" for k, v in PANDA.items()),
        "[design]", 'continuity = "C1"', 'rest = "v"', "population = 6", "generations = 8"])
    (tmp_path / "p.toml").write_text(text + "\n")
    out = run_cli("run", tmp_path / "p.toml", "--data", tmp_path / "d", "--no-recordings")
    assert out.returncode == 0, out.stderr
    rows = pd.read_parquet(tmp_path / "d" / "results.parquet").sort_values("joint")
    assert len(rows) == 7 and (rows["status"] == "exact").all()
    via = np.array(PANDA["via"])
    for j, r in enumerate(rows.to_dict("records")):
        assert [r["via_0"], r["via_1"]] == via[:, j].tolist()
        best = {k: r[k] for k in ("q0", "final", "t_s", "n", "a")}
        best.update({k: [r[f"{k}_{i}"] for i in range(2)] for k in ("via", "t_v", "n_v", "a_v")})
        assert best["t_v"] == [1.2, 2.4]
        assert passes(best) <= 1e-12
        assert r["continuity_0"] == r["continuity_1"] == "C1"
    assert (rows["robot_toppra_status"] == "ok").all()
    # ruckig's multi-DOF motion passes every via pose (pipeline.baselines.jerk_joints)
    assert (rows["robot_ruckig_status"] == "ok").all() and (rows["robot_ruckig_duration"] > 0).all()


@pytest.mark.slow
def test_a_bad_via_pose_through_the_cli_is_one_line_and_exit_2(tmp_path):
    d = dict(PANDA, via=PANDA["via"][:1])
    text = "\n".join(['name = "pmv"', 'robot = "panda"', "[inputs]", "t_s = 3.6", "[via_points]",
                      "t_v = [1.2, 2.4]", "[joints]", *(f"{k} = {json.dumps(v)}" for k, v in d.items()),
                      "[design]", 'continuity = "C1"'])
    (tmp_path / "p.toml").write_text(text + "\n")
    out = run_cli("run", tmp_path / "p.toml", "--dry-run")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("p.toml: joints.via: expected 2 poses"), lines
