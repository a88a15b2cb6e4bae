"""Tests of pipeline.study: parsing, validation (one-line errors) and grid expansion."""

from __future__ import annotations

import copy
import itertools
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.baselines.registry import BASELINES
from pipeline.core import shapes
from pipeline.core.domain import domain_violations, pole_bound
from pipeline.study import COLUMNS, StudyError, case_id, load_study, parse_study
from pipeline.study.series import series_names, series_plan

EXAMPLE = Path(__file__).resolve().parents[2] / "studies" / "example.toml"
LINE = re.compile(r"^study\.toml: [A-Za-z0-9_.\[\]-]+: .+$")


def example() -> dict:
    with open(EXAMPLE, "rb") as f:
        return tomllib.load(f)


def base() -> dict:
    """A small valid study dict (2 x 2 x 2 = 8 cases) with every table present."""
    return {
        "name": "base",
        "description": "valid",
        "inputs": {
            "final": 120.0, "t_v": 1.5, "t_s": 3.0,
            "n": {"start": 2.0, "stop": 50.0, "num": 2, "log": True},
            "a": 1.0, "n_v": 1.91, "a_v": "c1",
        },
        "zip": {"wp": {"q0": [30.0, 10.0], "via": [180.0, 25.0], "label": ["x", "y"]}},
        "solver": {"method": ["closed-form", "fixed-point"], "tol": 1e-12, "max_iter": 1000,
                   "s_v0": "via"},
        "sampling": {"samples": 51},
        "baselines": {"williams": True, "ruckig": False},
        "limits": {"v_max": 200.0, "a_max": 500.0},
    }


def problems(data, source="study.toml") -> list[str]:
    with pytest.raises(StudyError) as info:
        parse_study(data, source)
    err = info.value
    assert str(err) == "\n".join(err.problems)
    assert err.problems
    return err.problems


def only(data) -> str:
    lines = problems(data)
    assert len(lines) == 1, lines
    return lines[0]


# ---------------------------------------------------------------- expansion


def test_example_expands():
    study = load_study(EXAMPLE)
    assert study.name == "example"
    assert study.source_text == EXAMPLE.read_text()
    assert study.source_path == EXAMPLE
    assert study.axes == [("inputs.n", 3), ("zip.waypoints", 2), ("solver.method", 2)]
    assert study.size == 12
    assert study.samples == 101
    assert study.baselines["williams"] and not study.baselines["ruckig"]
    assert not study.limits_first
    df = study.cases()
    assert list(df.columns) == list(COLUMNS)
    assert len(df) == 12
    assert df["case_id"].is_unique
    assert df["case_id"].str.fullmatch(r"[0-9a-f]{16}").all()
    for c in ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v", "tol", "s_v0",
              "v_max", "a_max", "j_max"):
        assert df[c].dtype == np.float64, c
    assert df["max_iter"].dtype == np.int64 and df["samples"].dtype == np.int64
    # the product in file order: n slowest, then the zip group, then the method
    assert df["n"].tolist()[::4] == [2.0, pytest.approx(math.sqrt(160.0)), 80.0]
    assert df["n"].iloc[0] == 2.0 and df["n"].iloc[-1] == 80.0  # inclusive ends, exact
    assert df["label"].tolist()[:4] == ["fig8", "fig8", "low-via", "low-via"]
    assert df["q0"].tolist()[:4] == [30.0, 30.0, 10.0, 10.0]
    assert df["method"].tolist()[:2] == ["closed-form", "fixed-point"]
    assert (df["a_v_rule"] == "c1").all() and (df["a_rule"] == "").all()
    assert df["s_v0"].isna().all() and df["v_max"].isna().all()
    assert all(case_id(row) == row["case_id"] for _, row in df.iterrows())


def test_c1_rule_figure8():
    a_v = load_study(EXAMPLE).cases()["a_v"]
    # Figure 8's a_v = 0.8734 = 1.5 - log_1.91(1.5) = 0.8734151...
    assert np.allclose(a_v, 0.873415, atol=1e-6)
    assert np.all(a_v == shapes.c1_a_v(1.5, 1.91))


def test_other_rules():
    d = base()
    d["inputs"].update(n_v="c2", a_v="c2", n="rest2", a="rest2")
    df = parse_study(d).cases()
    n_v, a_v = shapes.c2_via_shape(1.5)
    n, a = shapes.rest2_shape(3.0)
    assert (df["n_v"] == n_v).all() and (df["a_v"] == a_v).all()
    assert (df["n"] == n).all() and (df["a"] == a).all()
    assert (df[["n_rule", "a_rule"]] == "rest2").all().all()
    assert (df[["n_v_rule", "a_v_rule"]] == "c2").all().all()
    d = base()
    d["inputs"].update(a="rest", n=[2.0, 5.0])
    df = parse_study(d).cases()
    assert df["a"].tolist() == [shapes.rest_a(3.0, n) for n in df["n"]]


def test_case_ids_stable_across_studies_and_orders():
    ids = load_study(EXAMPLE).cases().set_index(["q0", "n", "method"])["case_id"]
    d = example()
    d["name"], d["description"] = "other", "reordered"
    d["inputs"] = dict(reversed(list(d["inputs"].items())))
    d["zip"]["waypoints"] = {k: v[::-1] for k, v in reversed(d["zip"]["waypoints"].items())}
    d["zip"]["waypoints"]["label"] = ["p", "q"]
    d["solver"] = {"max_iter": 100000, "method": ["fixed-point", "closed-form"], "tol": 1e-12}
    d["baselines"] = {"ruckig": True}
    other = parse_study(d).cases()
    assert list(other["q0"][:2]) == [10.0, 10.0]  # a different order
    assert sorted(other["case_id"]) == sorted(ids)
    assert all(ids[(r.q0, r.n, r.method)] == r.case_id for r in other.itertuples())
    # one case on its own, its inputs written differently (ints, the rule's value)
    single = {"name": "one", "inputs": {"q0": 30, "via": 180, "final": 120, "t_v": 1.5,
                                        "t_s": 3, "n": 80, "a": 2, "n_v": 1.91,
                                        "a_v": shapes.c1_a_v(1.5, 1.91)},
              "solver": {"method": "fixed-point"}, "sampling": {"samples": 101}}
    assert parse_study(single).cases()["case_id"].item() == ids[(30.0, 80.0, "fixed-point")]
    # anything that changes the case changes the id
    for change in ({"samples": 102}, {"tol": 1e-10}, {"max_iter": 7}, {"s_v0": 0.0}):
        d = copy.deepcopy(single)
        if "samples" in change:
            d["sampling"] = change
        else:
            d["solver"].update(change)
        assert parse_study(d).cases()["case_id"].item() != ids[(30.0, 80.0, "fixed-point")]


def test_point_to_point():
    d = base()
    for k in ("t_v", "n_v", "a_v"):
        del d["inputs"][k]
    del d["zip"]["wp"]["via"]
    df = parse_study(d).cases()
    assert len(df) == 8
    assert df[["via", "t_v", "n_v", "a_v"]].isna().all().all()
    assert (df[["a_v_rule", "n_v_rule"]] == "").all().all()
    # via = "none" everywhere: the via inputs must go too (as when via is omitted)
    d = base()
    d["zip"]["wp"]["via"] = ["none", "none"]
    assert only(d) == ('study.toml: zip.wp.via: via = "none" (point to point) but t_v, n_v, a_v '
                       "are given: remove them, or give a via point")
    for k in ("t_v", "n_v", "a_v"):
        del d["inputs"][k]
    df = parse_study(d).cases()
    assert df[["via", "t_v", "n_v", "a_v"]].isna().all().all()
    # mixed: one waypoint set point-to-point, one via-point
    d = base()
    d["zip"]["wp"]["via"] = ["none", 25.0]
    df = parse_study(d).cases()
    p2p = df["label"] == "x"
    assert df.loc[p2p, ["via", "t_v", "a_v"]].isna().all().all()
    assert df.loc[~p2p, ["via", "t_v", "a_v"]].notna().all().all()
    assert (df.loc[p2p, "a_v_rule"] == "").all() and (df.loc[~p2p, "a_v_rule"] == "c1").all()
    # a scalar via = "none" with the rest omitted
    d = {"name": "p2p", "inputs": {"q0": 0, "final": 4, "t_s": 3, "n": 2, "a": 0, "via": "none"}}
    row = parse_study(d).cases().iloc[0]
    assert math.isnan(row["via"]) and row["final"] == 4.0


def test_limits_and_solver_axes():
    d = base()
    d["limits"] = {"v_max": [100.0, 200.0], "a_max": {"start": 100, "stop": 500, "num": 3}}
    d["solver"]["s_v0"] = ["via", 0.5]
    study = parse_study(d)
    assert study.limits_first
    assert study.axes == [("inputs.n", 2), ("zip.wp", 2), ("solver.method", 2),
                          ("solver.s_v0", 2), ("limits.v_max", 2), ("limits.a_max", 3)]
    df = study.cases()
    assert len(df) == study.size == 96
    assert df["case_id"].is_unique
    assert sorted(set(df["a_max"])) == [100.0, 300.0, 500.0]
    assert df["j_max"].isna().all()
    assert df["s_v0"].isna().sum() == 48 and (df["s_v0"] == 0.5).sum() == 48


def test_describe():
    study = load_study(EXAMPLE)
    text = study.describe(k=3)
    assert "12 cases" in text
    assert "inputs.n (3) x zip.waypoints (2) x solver.method (2)" in text
    ids = study.cases()["case_id"]
    assert all(i in text for i in ids[:3]) and ids[3] not in text


# ---------------------------------------------------------------- malformed input, one by one


def mutate(fn):
    d = base()
    fn(d)
    return d


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        # unknown keys at every level, with a did-you-mean
        (lambda d: d.update(nmae="x"), 'nmae: unknown key (did you mean "name"?)'),
        (lambda d: d["inputs"].update(qq0=1.0), 'inputs.qq0: unknown key (did you mean "q0"?)'),
        (lambda d: d["solver"].update(tols=1.0), 'solver.tols: unknown key (did you mean "tol"?)'),
        (lambda d: d["sampling"].update(sample=3), "sampling.sample: unknown key"),
        (lambda d: d["baselines"].update(wiliams=True),
         'baselines.wiliams: unknown key (did you mean "williams"?)'),
        (lambda d: d["limits"].update(jmax=1.0),
         'limits.jmax: unknown key (did you mean "j_max"?)'),
        (lambda d: d["zip"]["wp"].update(fnal=[1.0, 2.0]), "zip.wp.fnal: unknown key"),
        (lambda d: d["inputs"]["n"].update(step=1), 'inputs.n.step: unknown key (did you mean'),
        (lambda d: d["inputs"].update({"a b": 1}), 'inputs.a_b: unknown key "a b"'),
        # wrong types
        (lambda d: d["inputs"].update(t_s=True), "inputs.t_s: expected a number, got a boolean"),
        (lambda d: d["inputs"].update(final="abc"),
         "inputs.final: expected a number, got a string"),
        (lambda d: d["inputs"].update(a_v="c1x"),
         'inputs.a_v: unknown value "c1x" (did you mean "c1"?): expected a number, "none", "c1"'),
        (lambda d: d["inputs"].update(n="c2"), 'inputs.n: unknown value "c2"'),
        (lambda d: d["inputs"].update(final=[1.0, [2.0]]), "inputs.final[1]: expected a number"),
        (lambda d: (d["zip"]["wp"].pop("label"), d["inputs"].update(label=3)),
         "inputs.label: expected a string, got a number"),
        (lambda d: d["zip"]["wp"].update(label=["x", 2]), "zip.wp.label[1]: expected a string"),
        (lambda d: d["solver"].update(method=3), 'solver.method: expected "closed-form" or'),
        (lambda d: d["solver"].update(max_iter=1e5), "solver.max_iter: expected an integer"),
        (lambda d: d["sampling"].update(samples=51.0), "sampling.samples: expected an integer"),
        (lambda d: d["baselines"].update(ruckig="yes"), "baselines.ruckig: expected true or false"),
        (lambda d: d.update(name=3), "name: a number (3) is not a valid name"),
        (lambda d: d.update(description=[]), "description: expected a string, got an array"),
        (lambda d: d.update(solver=[]), "solver: expected a table, got an array"),
        (lambda d: d["zip"]["wp"].update(q0=1.0), "zip.wp.q0: expected a list"),
        # empty axes and bad ranges
        (lambda d: d["inputs"].update(a=[]), "inputs.a: empty list"),
        (lambda d: d["solver"].update(method=[]), "solver.method: empty list"),
        (lambda d: d["inputs"]["n"].update(num=0), "inputs.n.num: num = 0: an axis needs at least"),
        (lambda d: d["inputs"]["n"].update(num=2.5), "inputs.n.num: expected an integer"),
        (lambda d: d["inputs"]["n"].pop("start"), "inputs.n.start: missing: a range table needs"),
        (lambda d: d["inputs"]["n"].update(start=0.0),
         "inputs.n.log: log = true needs start and stop > 0 (got start = 0, stop = 50)"),
        (lambda d: d["inputs"]["n"].update(log="yes"), "inputs.n.log: expected true or false"),
        (lambda d: d["inputs"]["n"].update(stop=math.inf), "inputs.n.stop: expected a finite"),
        # zip groups and duplicate keys
        (lambda d: d["zip"]["wp"]["via"].append(1.0),
         "zip.wp: lists of unequal length: q0 has 2, via has 3, label has 2"),
        (lambda d: d["inputs"].update(q0=1.0), "zip.wp.q0: q0 is also set in inputs.q0"),
        (lambda d: d["zip"].update(two={"via": [1.0]}),
         "zip.two.via: via is also set in zip.wp.via"),
        (lambda d: d["zip"].update(e={}), "zip.e: empty zip group"),
        (lambda d: (d["zip"].update({"a b": {"final": [1.0]}}), d["inputs"].pop("final")),
         'zip.a_b: group name "a b" may only use'),
        # missing inputs, via and t_v
        (lambda d: d["inputs"].pop("final"), "inputs.final: missing: required"),
        (lambda d: d["inputs"].pop("t_v"), "inputs.t_v: missing: via is given without t_v"),
        (lambda d: d["inputs"].pop("a_v"), "inputs.a_v: missing: required when via is given"),
        (lambda d: d["zip"]["wp"].pop("via"), "inputs.via: missing: t_v is given without via"),
        (lambda d: d.pop("inputs"), "inputs: missing: required table"),
        (lambda d: d.pop("name"), "name: missing: required"),
        (lambda d: d["limits"].pop("a_max"), "limits.a_max: missing: required in limits-first"),
        # solver, sampling, name
        (lambda d: d["solver"].update(method="closed_form"),
         'solver.method: unknown value "closed_form" (did you mean "closed-form"?)'),
        (lambda d: d["solver"].update(tol=0.0), "solver.tol: must be a finite number > 0 (got 0)"),
        (lambda d: d["solver"].update(tol=math.nan), "solver.tol: must be a finite number > 0"),
        (lambda d: d["solver"].update(tol=[1e-9, -1.0]), "solver.tol[1]: must be a finite"),
        (lambda d: d["solver"].update(max_iter=0), "solver.max_iter: must be at least 1 (got 0)"),
        (lambda d: d["solver"].update(s_v0=math.inf), 'solver.s_v0: must be a finite number or'),
        (lambda d: d["sampling"].update(samples=2), "sampling.samples: must be at least 3 (got 2)"),
        (lambda d: d.update(name="Fig 8"), 'name: "Fig 8" is not a valid name'),
        (lambda d: d.update(name="-x"), 'name: "-x" is not a valid name'),
        (lambda d: d["limits"].update(v_max=-1.0), "limits.v_max: must be a finite number > 0"),
        # integers within int64 and reason, names within a file name
        (lambda d: d["solver"].update(max_iter=2**63),
         "solver.max_iter: must be at most 1_000_000_000 (got 9_223_372_036_854_775_808)"),
        (lambda d: d["sampling"].update(samples=10**9),
         "sampling.samples: must be at most 100_000 (got 1_000_000_000)"),
        (lambda d: d.update(name="x" * 101), 'name: "' + "x" * 40 + '..." is too long (101 characters)'),
        # the via term without via
        (lambda d: d["zip"]["wp"].update(via=["none", "none"]),
         'zip.wp.via: via = "none" (point to point) but t_v, n_v, a_v are given'),
        (lambda d: (d["inputs"].update(via="none"), d["zip"]["wp"].pop("via"),
                    d["inputs"].update(t_v="none", n_v="none")),
         'inputs.via: via = "none" (point to point) but a_v is given: remove them'),
        (lambda d: (d["zip"]["wp"].pop("via"), d["inputs"].pop("t_v")),
         "inputs.via: missing: n_v, a_v are given without via (give via, or omit them"),
        # a refused via is named as given, not taken for "none" (issue 23)
        (lambda d: (d["zip"]["wp"].pop("via"), d["inputs"].update(via="x")),
         'inputs.via: unknown value "x": expected a number or "none"'),
        (lambda d: d["zip"]["wp"].update(via=["x", 25.0]),
         'zip.wp.via[0]: unknown value "x": expected a number or "none"'),
        # repeated cases
        (lambda d: d["solver"].update(method=["fixed-point", "fixed-point"]),
         "solver.method: case 2 repeats case 1: the same inputs give the same case_id"),
        (lambda d: d["zip"]["wp"].update(q0=[1.0, 1.0], via=[2.0, 2.0]), "zip.wp: case 3 repeats"),
    ],
)
def test_malformed(change, expected):
    line = only(mutate(change))
    assert LINE.match(line), line
    assert expected in line, line


def test_domain_summary_per_key():
    d = base()
    d["inputs"]["a"] = 2.8
    assert only(d) == (
        "study.toml: inputs.a: a = 2.8 is outside the domain: a < 2.4641 (the pole bound for "
        "t_s = 3) (8 of 8 cases; first: case 1)"
    )
    d = base()
    d["inputs"]["n_v"] = [1.91, 1.0, 0.5]
    d["inputs"]["a_v"] = 0.5
    assert only(d) == (
        "study.toml: inputs.n_v: n_v = 1.0 is outside the domain: n_v > 1 "
        "(16 of 24 cases; first: case 5); at this case n_v must be > 1 (bisected along "
        "inputs.n_v)"
    )
    d = base()
    d["zip"]["wp"]["via"] = [180.0, math.nan]
    d["inputs"]["q0"] = math.inf
    d["zip"]["wp"].pop("q0")
    lines = problems(d)
    assert lines == [
        "study.toml: inputs.q0: q0 = inf is outside the domain: a finite real number is required "
        "(8 of 8 cases; first: case 1)",
        "study.toml: zip.wp.via: via = nan is outside the domain: a finite real number is "
        "required (4 of 8 cases; first: case 3)",
    ]
    d = base()
    d["inputs"]["t_v"] = 3.5
    d["inputs"]["a_v"] = 0.5
    assert only(d).startswith("study.toml: inputs.t_v: t_v = 3.5 is outside the domain: "
                              "0 < t_v < t_s = 3 (8 of 8 cases")


def test_single_case_wording():
    d = base()
    d["inputs"]["n"] = 1.0
    d["zip"]["wp"] = {"q0": [30.0], "via": [180.0]}
    d["solver"]["method"] = "closed-form"
    assert only(d) == "study.toml: inputs.n: n = 1.0 is outside the domain: n > 1 (case 1 of 1)"


def test_rule_that_cannot_be_met():
    d = base()
    d["inputs"]["t_v"] = [0.8, 1.5]
    line = only(d)
    assert line == (
        f'study.toml: inputs.a_v: rule "c1" gives a_v = {0.8 - math.log(0.8) / math.log(1.91):.6g}'
        " at or above the pole bound 0.8 for t_v = 0.8, n_v = 1.91 (8 of 16 cases; first: case 1)"
        "; at this case t_v must be > 1 (bisected along inputs.t_v)"
    )
    d = base()
    del d["inputs"]["a"]
    d["inputs"]["n"] = 80.0
    d["zip"]["wp"]["a"] = ["rest", 1.0]
    b = 3.0 - math.log(3.0) / math.log(80.0)
    assert only(d) == (
        f'study.toml: zip.wp.a: rule "rest" gives a = {b:.6g} at or above the pole bound 2.4641 '
        "for t_s = 3, n = 80 (2 of 4 cases; first: case 1)"
    )
    d = base()
    d["inputs"].update(n_v="c2", a_v="c2", t_v=0.9)
    assert ('inputs.a_v: rule "c2" cannot be met: t_v = 0.9 is outside the domain: the '
            "zero-curvature rule needs t_v > 1") in only(d)
    d = base()
    d["inputs"].update(n="rest2", a=1.0)
    assert 'inputs.n: rule "rest2" needs a = "rest2" too (got a = 1)' in only(d)
    d = base()
    d["inputs"].update(n="rest2", a="rest2", t_s=1.0001, t_v=0.5, a_v=0.1)
    assert 'inputs.a: rule "rest2" cannot be met: ' in only(d)  # n = exp(2/(t_s - 1)) overflows
    d = base()
    d["zip"]["wp"]["t_v"] = [1.5, "none"]
    del d["inputs"]["t_v"]
    assert only(d).startswith('study.toml: zip.wp.t_v: t_v is "none" but via = 25 is given')


def test_all_problems_at_once():
    d = base()
    d["nmae"] = 1
    d["inputs"]["qq0"] = 1.0
    d["inputs"]["a"] = []
    d["solver"]["tol"] = -1.0
    d["sampling"]["samples"] = 1
    d["zip"]["wp"]["via"].append(3.0)
    lines = problems(d)
    assert len(lines) == 6
    assert all(LINE.match(x) for x in lines)


def test_load_study_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[inputs\nq0 = 1\n')
    with pytest.raises(StudyError) as info:
        load_study(bad)
    (line,) = info.value.problems
    assert re.fullmatch(r"bad\.toml: syntax: .*line 2, column \d+.*", line), line
    with pytest.raises(StudyError, match=r"^missing\.toml: file: cannot read"):
        load_study(tmp_path / "missing.toml")
    bad.write_bytes(b'name = "\xff"\n')
    with pytest.raises(StudyError, match=r"^bad\.toml: file: not UTF-8"):
        load_study(bad)
    nan = tmp_path / "nan.toml"
    nan.write_text(EXAMPLE.read_text().replace("final = 120.0", "final = nan"))
    with pytest.raises(StudyError) as info:
        load_study(nan)
    assert info.value.problems == [
        "nan.toml: inputs.final: final = nan is outside the domain: a finite real number is "
        "required (12 of 12 cases; first: case 1)"]
    good = tmp_path / "dir" / "s.toml"
    good.parent.mkdir()
    good.write_text(EXAMPLE.read_text().replace("samples = 101", "samples = 2"))
    with pytest.raises(StudyError, match=r"^s\.toml: sampling\.samples: must be at least 3"):
        load_study(good)


def test_design_integers_within_int64():
    d = {"name": "d", "inputs": {"q0": 30.0, "via": 180.0, "final": 120.0, "t_v": 1.5,
                                 "t_s": 3.0}, "design": {"seed": 2**63}}
    assert only(d) == ("study.toml: design.seed: must be at most 9_223_372_036_854_775_807 "
                       "(got 9_223_372_036_854_775_808)")


def test_many_problems_are_worded_from_the_first_cases(monkeypatch):
    d = base()
    d["inputs"]["a"] = [2.8, 3.0]
    d["inputs"]["n_v"] = [1.91, 0.5]
    monkeypatch.setattr("pipeline.study.inputs._WORDED", 3)  # 3 of 16 input combinations
    assert problems(d) == [
        "study.toml: inputs.a: a = 2.8 is outside the domain: a < 2.4641 (the pole bound for "
        "t_s = 3) (first: case 1)",
        "study.toml: inputs.n_v: n_v = 0.5 is outside the domain: n_v > 1 (first: case 5)",
        "study.toml: inputs: 32 of 32 cases are outside the domain or break a rule; the lines "
        "above word the first 6 of them",
    ]
    monkeypatch.setattr("pipeline.study.inputs._WORDED", 16)  # all: the counts
    assert problems(d)[1] == ("study.toml: inputs.n_v: n_v = 0.5 is outside the domain: n_v > 1 "
                              "(16 of 32 cases; first: case 5)")


def test_repeats_made_by_a_rule_are_found():
    d = base()
    n, a = shapes.rest2_shape(3.0)
    del d["inputs"]["n"], d["inputs"]["a"]
    d["inputs"].update(q0=30.0, via=180.0)
    d["zip"]["wp"] = {"n": ["rest2", n], "a": ["rest2", a]}
    assert only(d).startswith("study.toml: zip.wp: case 3 repeats case 1: the same inputs give "
                              "the same case_id (2 repeated cases of 4)")


def test_grid_limit():
    d = base()
    d["inputs"]["a"] = {"start": 0.0, "stop": 1.0, "num": 10**9}
    assert "inputs.a: the grid has" in only(d)


# ---------------------------------------------------------------- hypothesis

SAFE_KEY = st.text("abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=8)
WRONG_NUMBER = st.one_of(st.booleans(), st.text(max_size=5).filter(
    lambda s: s not in ("none", "c1", "c2", "rest", "rest2")), st.just({"x": 1}),
    st.just([[1.0]]), st.just({}))
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def _tables(d):
    """(path, table) of every table a key can be added to."""
    out = [("", d), ("inputs", d["inputs"]), ("solver", d["solver"]),
           ("sampling", d["sampling"]), ("baselines", d["baselines"]), ("limits", d["limits"]),
           ("zip.wp", d["zip"]["wp"])]
    return out + [("inputs.n", d["inputs"]["n"])] if isinstance(d["inputs"].get("n"), dict) \
        else out


def m_unknown_key(d, data):
    _, table = data.draw(st.sampled_from(_tables(d)))
    key = data.draw(SAFE_KEY.filter(lambda k: k not in table and k not in (
        "q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v", "label", "name",
        "description", "inputs", "zip", "solver", "sampling", "baselines", "limits", "method",
        "tol", "max_iter", "s_v0", "samples", *BASELINES, "v_max", "a_max", "j_max", "kind",
        "start", "stop", "num", "log")))
    table[key] = data.draw(st.one_of(st.floats(), st.text(max_size=3), st.booleans()))


def m_wrong_type(d, data):
    target = data.draw(st.sampled_from(["q0", "final", "t_s", "a", "n_v", "tol", "max_iter",
                                        "samples", "williams", "name", "method", "s_v0"]))
    bad = data.draw(WRONG_NUMBER)
    if target in ("q0", "final", "t_s", "a", "n_v"):
        d["inputs"][target] = bad if data.draw(st.booleans()) else [1.0, bad]
    elif target in ("tol", "max_iter", "method", "s_v0"):
        if target == "s_v0" and bad == "via":
            bad = True
        d["solver"][target] = bad if target != "max_iter" else data.draw(
            st.one_of(WRONG_NUMBER, st.floats(), st.integers(max_value=0)))
    elif target == "samples":
        d["sampling"]["samples"] = data.draw(st.one_of(WRONG_NUMBER, st.floats(),
                                                       st.integers(max_value=2)))
    elif target == "williams":
        d["baselines"]["williams"] = data.draw(st.one_of(st.integers(), st.text(max_size=3)))
    else:
        d["name"] = data.draw(st.one_of(st.integers(), st.booleans(),
                                        st.text(max_size=6).filter(
                                            lambda s: not re.fullmatch(r"[a-z0-9][a-z0-9._-]*",
                                                                       s))))


def m_empty(d, data):
    where = data.draw(st.sampled_from(["a", "q0", "method", "v_max", "num"]))
    if where == "a":
        d["inputs"]["a"] = []
    elif where == "q0":
        d["zip"]["wp"]["q0"] = []
    elif where == "method":
        d["solver"]["method"] = []
    elif where == "v_max":
        d["limits"]["v_max"] = []
    else:
        d["inputs"]["n"] = {"start": 2.0, "stop": 3.0, "num": data.draw(st.integers(-3, 0))}


def m_non_finite(d, data):
    key = data.draw(st.sampled_from(["q0", "final", "t_s", "n_v", "a", "t_v"]))
    v = data.draw(NON_FINITE)
    if key == "q0":
        d["zip"]["wp"]["q0"] = [v, 10.0][:: data.draw(st.sampled_from([1, -1]))]
    else:
        d["inputs"][key] = v if data.draw(st.booleans()) else [v, 1.0]


def m_out_of_domain(d, data):
    key, v = data.draw(st.sampled_from([("n", 1.0), ("n", 0.5), ("a", 2.8), ("a", 10.0),
                                        ("t_v", 3.0), ("t_v", -1.0), ("n_v", 1.0),
                                        ("t_s", -3.0), ("t_s", 0.0), ("a_v", 1.5)]))
    d["inputs"][key] = v


def m_unequal_zip(d, data):
    key = data.draw(st.sampled_from(["q0", "via", "label"]))
    extra = {"label": "z"}.get(key, 1.0)
    # longer than every other list of the group, so later mutations cannot make it equal again
    others = [len(v) for k, v in d["zip"]["wp"].items() if k != key and isinstance(v, list)]
    d["zip"]["wp"][key] = [extra] * ((max(others) if others else 2) + data.draw(st.integers(1, 2)))


def m_duplicate_key(d, data):
    if data.draw(st.booleans()):
        d["inputs"][data.draw(st.sampled_from(["q0", "via", "label"]))] = 1.0
    else:
        d["zip"]["other"] = {data.draw(st.sampled_from(["q0", "via", "final", "t_s"])): [1.0, 2.0]}


MUTATIONS = [m_unknown_key, m_wrong_type, m_empty, m_non_finite, m_out_of_domain, m_unequal_zip,
             m_duplicate_key]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(MUTATIONS), min_size=1, max_size=3), st.data())
def test_malformed_studies_give_one_line_problems(mutations, data):
    d = base()
    for m in mutations:
        m(d, data)
    lines = problems(d)
    for line in lines:
        assert LINE.match(line), line
        assert "\n" not in line and "Traceback" not in line


def _axis(data, values, position=False):
    """A scalar, a list or a range table over valid values (distinct when several).

    Positions are scalars or lists on a 0.001 grid: two of them are equal or 0.001 apart,
    a move float64 resolves (``pipeline.core.domain.MOVE_MIN``)."""
    lo, hi = values
    kind = data.draw(st.sampled_from(["scalar", "list"] if position else ["scalar", "list", "range"]))
    x = st.floats(lo, hi, allow_nan=False)
    if position:
        x = x.map(lambda v: round(v, 3) + 0.0)
    if kind == "scalar":
        return data.draw(x)
    if kind == "list":
        return data.draw(st.lists(x, min_size=1, max_size=2, unique=True).filter(
            lambda v: len(v) < 2 or abs(v[0] - v[1]) > 1e-6 * (1 + abs(v[0]))))
    if hi - lo < 0.02:
        return data.draw(x)
    start = data.draw(st.floats(lo, hi - 0.01))
    stop = data.draw(st.floats(start + 0.01, hi))
    return {"start": start, "stop": stop, "num": data.draw(st.integers(1, 3)),
            "log": lo > 0 and data.draw(st.booleans())}


def _all(v):
    if isinstance(v, dict):
        return [v["start"], v["stop"]]
    return v if isinstance(v, list) else [v]


def _rule_ok(fn, *grids):
    try:
        for args in itertools.product(*grids):
            fn(*args)
    except (ValueError, OverflowError):
        return False
    return True


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_valid_studies_expand_inside_the_domain(data):
    t_s = _axis(data, (0.5, 5.0))
    ts_min = min(_all(t_s))
    inputs = {"q0": _axis(data, (-360.0, 360.0), True), "final": _axis(data, (-360.0, 360.0), True),
              "t_s": t_s, "n": _axis(data, (1.05, 100.0))}
    inputs["a"] = _axis(data, (float(pole_bound(ts_min)) - 5.0, float(pole_bound(ts_min)) - 0.01))
    end_rule = data.draw(st.sampled_from(["", "rest", "rest2"]))
    if end_rule == "rest" and _rule_ok(shapes.rest_a, _all(t_s), _all(inputs["n"])):
        inputs["a"] = "rest"
    if end_rule == "rest2" and _rule_ok(shapes.rest2_shape, _all(t_s)):
        inputs["n"] = inputs["a"] = "rest2"
    via = data.draw(st.booleans())
    if via:
        inputs["via"] = _axis(data, (-360.0, 360.0), True)
        inputs["t_v"] = _axis(data, (0.05 * ts_min, 0.95 * ts_min))
        tv_min = min(_all(inputs["t_v"]))
        inputs["n_v"] = _axis(data, (1.05, 100.0))
        inputs["a_v"] = _axis(data, (float(pole_bound(tv_min)) - 5.0,
                                     float(pole_bound(tv_min)) - 0.01))
        rule = data.draw(st.sampled_from(["", "c1", "c2"]))
        if rule == "c1" and _rule_ok(shapes.c1_a_v, _all(inputs["t_v"]), _all(inputs["n_v"])):
            inputs["a_v"] = "c1"
        if rule == "c2" and _rule_ok(shapes.c2_via_shape, _all(inputs["t_v"])):
            inputs["n_v"] = inputs["a_v"] = "c2"
    elif data.draw(st.booleans()):
        inputs["via"] = "none"
    keys = list(inputs)
    order = data.draw(st.permutations(keys))
    d = {"name": "valid", "inputs": {k: inputs[k] for k in order},
         "solver": {"method": data.draw(st.sampled_from(
             ["closed-form", "fixed-point", ["closed-form", "fixed-point"]]))}}
    if data.draw(st.booleans()):
        d["zip"] = {"z": {"label": ["p", "q"], "final": [1.0, 2.0]}}
        del d["inputs"]["final"]
    if data.draw(st.booleans()):
        d["limits"] = {"v_max": 100.0, "a_max": [300.0, 400.0]}
    study = parse_study(d)
    df = study.cases()
    assert len(df) == study.size == math.prod(n for _, n in study.axes)
    assert df["case_id"].is_unique
    assert [case_id(row) for _, row in df.iterrows()] == df["case_id"].tolist()
    for r in df.itertuples():
        v = None if math.isnan(r.via) else r.via
        assert domain_violations(r.q0, r.final, r.t_s, r.n, r.a, via=v, t_v=r.t_v,
                                 n_v=r.n_v, a_v=r.a_v) == []
    for r in df.itertuples():  # rules resolved per case
        if r.a_rule == "rest":
            assert r.a == shapes.rest_a(r.t_s, r.n)
        if r.a_rule == "rest2":
            assert (r.n, r.a) == shapes.rest2_shape(r.t_s) and r.n_rule == "rest2"
        if r.a_v_rule == "c1":
            assert r.a_v == shapes.c1_a_v(r.t_v, r.n_v)
        if r.a_v_rule == "c2":
            assert (r.n_v, r.a_v) == shapes.c2_via_shape(r.t_v) and r.n_v_rule == "c2"
    assert (df["a_v_rule"] != "").any() == (via and inputs["a_v"] in ("c1", "c2"))


# ---------------------------------------------------------------- series names


def _series(d) -> list[str]:
    return parse_study(d).cases()["series"].tolist()


def test_series_of_a_sweep_names_the_varied_inputs():
    d = base()
    del d["zip"], d["limits"]
    d["inputs"].update(q0=30.0, via=180.0, n={"start": 2.0, "stop": 80.0, "num": 3, "log": True})
    d["solver"]["method"] = "closed-form"
    assert _series(d) == ["n=2", "n=12.65", "n=80"]
    d["solver"]["method"] = ["closed-form", "fixed-point"]  # other varied columns follow
    assert _series(d)[:2] == ["n=2 method=closed-form", "n=2 method=fixed-point"]
    d["solver"]["method"] = "closed-form"
    d["inputs"]["n"] = [2.00001, 2.00002, 3.0]  # 4 digits would not tell them apart
    assert _series(d) == ["n=2.00001", "n=2.00002", "n=3"]


def test_series_names_tell_apart_values_at_the_ends_of_the_floats():
    """Subnormal and near-overflow numbers (found by the dev profile: 5e-324 was divided by
    10 ** -327, which is 0): each its own name, as ``%g`` prints it."""
    for values in ([1.0, 5e-324], [5e-324, 1e-323, 1.5e-323], [2.2e-308, 2.3e-308],
                   [1e300, 1.0000000001e300, -1.7e300]):
        v = np.array(values)
        plan = series_plan({"q0": v}, {})
        names = series_names(plan, pd.DataFrame({"case_id": ["x"] * len(v), "q0": v}))
        assert len(set(names)) == len(values), names
        assert [float(n.removeprefix("q0=")) for n in names] == pytest.approx(values, rel=1e-9)


def test_series_of_a_labelled_zip_is_its_label_and_what_varies_within_it():
    study = load_study(EXAMPLE)  # labels fig8, low-via x n (3) x method (2)
    cases = study.cases()
    assert cases["series"].iloc[:2].tolist() == ["fig8 n=2 method=closed-form",
                                                 "fig8 n=2 method=fixed-point"]
    assert cases["series"].is_unique
    d = base()
    d["inputs"]["n"] = 2.0
    d["solver"]["method"] = "closed-form"
    del d["limits"]
    assert _series(d) == ["x", "y"]


def test_series_of_a_label_less_list_without_inputs_table():
    d = {"name": "list", "zip": {"c": {
        "q0": [0.0, 10.0], "via": [5.0, "none"], "final": [20.0, 30.0], "t_v": [1.5, "none"],
        "t_s": [3.0, 4.0], "n": [2.0, 2.0], "a": [0.0, 1.0], "n_v": [2.0, "none"],
        "a_v": [0.5, "none"]}}}
    study = parse_study(d)
    assert study.kind == "cases"
    assert _series(d) == ["q0=0 via=5 final=20 t_v=1.5 t_s=3 a=0 n_v=2 a_v=0.5",
                          "q0=10 via=none final=30 t_v=none t_s=4 a=1 n_v=none a_v=none"]
    one = {"name": "one", "zip": {"c": {k: [v[0]] for k, v in d["zip"]["c"].items()}}}
    cases = parse_study(one).cases()
    assert cases["series"].tolist() == [cases["case_id"].iloc[0][:8]]


def test_series_does_not_change_case_ids():
    from pipeline.study import case_id

    cases = load_study(EXAMPLE).cases()
    assert [case_id(r) for r in cases.to_dict("records")] == cases["case_id"].tolist()


def test_a_zip_group_that_sets_too_little_needs_the_inputs_table():
    d = base()
    del d["inputs"]
    assert only(d) == ("study.toml: inputs: missing: required table of model inputs (the zip "
                       "groups set q0, via, label; missing final, t_s, n, a, t_v, n_v, a_v)")


def test_a_rule_inside_the_pole_margin_says_so():
    d = base()
    t_v = 4.0  # c1: a_v = t_v - ln t_v / ln n_v, just below the bound 3 (margin 4e-9)
    d["inputs"].update(t_v=t_v, t_s=8.0, n_v=math.exp(math.log(t_v) / (1 + 5e-10)), n=2.0)
    d["zip"]["wp"] = {"q0": [30.0], "via": [180.0]}
    d["solver"]["method"] = "closed-form"
    del d["limits"]
    assert only(d) == ('study.toml: inputs.a_v: rule "c1" gives a_v = 2.999999999, within the '
                       "rounding margin 4e-09 of the pole bound 3 for t_v = 4, n_v = 4 "
                       "(case 1 of 1)")


def test_report_cases_are_checked_against_the_study():
    d = base()
    d["report"] = {"cases": ["x", "nope"]}
    assert only(d).startswith('study.toml: report.cases[1]: "nope" is not a label, case id or '
                              "series name of this study")
    ids = parse_study(base()).cases()["case_id"]
    d["report"] = {"cases": ["y", ids.iloc[3]]}
    assert parse_study(d).report == {"cases": ["y", ids.iloc[3]]}
    d["report"] = {"cases": "x"}
    assert only(d) == ("study.toml: report.cases: expected a list of labels or case ids, got a "
                       'string ("x")')
