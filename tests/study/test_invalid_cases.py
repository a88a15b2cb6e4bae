"""Grids with cases outside the model's domain (issue 23, item 7): ``[grid] invalid = "skip"``
(or ``run --invalid skip``) keeps them as ``invalid`` rows and runs the rest; the default refuses
the grid and says where the swept input must lie at the failing case; ``report`` names the
study file the run was made from.  Real CLI runs, real parquet, real reports.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tomllib

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.core.domain import pole_bound
from pipeline.errors import StudyError
from pipeline.report.run import load_run
from pipeline.study import parse_study
from tests.support.runs import ROOT, run_cli

#: A sweep over n with the rest rule at t_s = 2.5: a = t_s - ln t_s / ln n reaches the pole
#: bound 2 sqrt(2.5) - 1 = 2.16228 at n = 15.0766, so n = 16 and 20 are outside the domain.
SWEEP = """\
name = "{name}"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 2.5
n = {n}
a = "rest"
n_v = 1.91
a_v = "c1"
[sampling]
samples = 51
[baselines]
williams = true
{grid}"""
ALL_N, VALID_N = [2.0, 4.0, 8.0, 12.0, 16.0, 20.0], [2.0, 4.0, 8.0, 12.0]


def _study(tmp_path, name, n, grid=""):
    path = tmp_path / f"{name}.toml"
    path.write_text(SWEEP.format(name=name, n=n, grid=grid))
    return path


def test_a_skipping_grid_keeps_its_invalid_cases_as_rows_and_solves_the_rest_as_a_run_of_them_alone(
        tmp_path):
    skip, valid = _study(tmp_path, "my-limits", ALL_N), _study(tmp_path, "my-valid", VALID_N)
    r = run_cli("run", skip, "--invalid", "skip", "--data", tmp_path / "skip", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert re.search(r"my-limits: 6 cases \(4 exact, 2 invalid\) in [\d.]+ s", r.stdout), r.stdout
    r = run_cli("run", valid, "--data", tmp_path / "valid", "--workers", "1")
    assert r.returncode == 0, r.stderr
    rows = pd.read_parquet(tmp_path / "skip" / "results.parquet")
    alone = pd.read_parquet(tmp_path / "valid" / "results.parquet")
    assert rows["n"].tolist() == ALL_N  # in case order
    bad = rows[rows["status"] == "invalid"]
    assert bad["n"].tolist() == [16.0, 20.0]
    for n, msg in zip(bad["n"], bad["message"], strict=True):
        assert msg.startswith('inputs.a: rule "rest" gives a = '), msg
        assert f"at or above the pole bound 2.16228 for t_s = 2.5, n = {n:g}" in msg
    results = [c for c in rows.columns if c not in parse_study(
        tomllib.loads(skip.read_text()), invalid="skip").columns]
    for c in results:
        if c in ("status", "message"):
            continue
        v = bad[c]
        if pd.api.types.is_numeric_dtype(v):
            assert v.isna().all(), (c, v.tolist())
        else:
            assert v.eq("").all(), (c, v.tolist())
    # the valid cases: the same ids and the same results as a run of them alone
    ok = rows[rows["status"] != "invalid"].reset_index(drop=True)
    assert ok["case_id"].tolist() == alone["case_id"].tolist()
    assert list(ok.columns) == list(alone.columns)
    for c in ok.columns:
        if c == "solve_time" or c.endswith("_time"):
            continue
        if pd.api.types.is_float_dtype(ok[c]):
            np.testing.assert_allclose(ok[c].to_numpy(), alone[c].to_numpy(), rtol=1e-12,
                                       atol=0, equal_nan=True, err_msg=c)
        else:
            assert ok[c].astype(str).tolist() == alone[c].astype(str).tolist(), c
    # the report counts them and lists why
    r = run_cli("report", "my-limits", "--data", tmp_path / "skip", "--out", tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "| invalid | 2 |" in md
    assert "`invalid`: 2 cases outside the model's domain" in md
    assert md.count("at or above the pole bound 2.16228") == 2
    assert "# the cases that did not solve" not in md  # the others solved: none more to view
    # the viewer's picks leave them out (they have no recording); asked for, one line
    r = run_cli("view", "my-limits", "--data", tmp_path / "skip", "--best", "overshoot:max",
                "--limit", "6", "--print")
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith("4 cases -> ")
    r = run_cli("view", "my-limits", "--data", tmp_path / "skip", "--case", bad["case_id"].iloc[0],
                "--print")
    assert (r.returncode, r.stderr) == (2, f"error: --case {bad['case_id'].iloc[0]}: status "
                                           "invalid (outside the domain, not solved and not "
                                           "recorded; its message says why)\n")


def test_the_study_key_skips_as_the_flag_does_and_the_flag_overrides_the_key():
    data = tomllib.loads(SWEEP.format(name="s", n=ALL_N, grid='[grid]\ninvalid = "skip"\n'))
    study = parse_study(data)
    assert (study.invalid, study.size, study.n_invalid) == ("skip", 6, 2)
    cases = study.cases()
    assert cases["invalid"].ne("").tolist() == [False] * 4 + [True] * 2
    flag = parse_study(tomllib.loads(SWEEP.format(name="s", n=ALL_N, grid="")), invalid="skip")
    assert flag.cases().equals(cases)
    with pytest.raises(StudyError, match="case 5"):
        parse_study(data, invalid="refuse")
    # a grid without invalid cases: no column, the same cases as without the key
    fine = tomllib.loads(SWEEP.format(name="s", n=VALID_N, grid='[grid]\ninvalid = "skip"\n'))
    assert "invalid" not in parse_study(fine).columns
    assert parse_study(fine).cases().equals(parse_study({**fine, "grid": {}}).cases())


def test_a_grid_with_every_case_invalid_is_refused_even_when_skipping():
    data = tomllib.loads(SWEEP.format(name="s", n=[16.0, 20.0], grid='[grid]\ninvalid = "skip"\n'))
    with pytest.raises(StudyError, match=r"\(2 of 2 cases; first: case 1\)"):
        parse_study(data)


@pytest.mark.parametrize("grid, message", [
    ({"invalid": "drop"}, 'grid.invalid: unknown value "drop": expected "refuse" or "skip"'),
    ({"invalid": True}, 'grid.invalid: expected "refuse" or "skip", got a boolean (true)'),
    ({"skip": "yes"}, "grid.skip: unknown key (allowed: invalid)"),
    ("skip", 'grid: expected a table, got a string ("skip")'),
])
def test_a_bad_grid_table_is_one_line_naming_the_key(grid, message):
    data = tomllib.loads(SWEEP.format(name="s", n=VALID_N, grid=""))
    with pytest.raises(StudyError) as err:
        parse_study({**data, "grid": grid})
    assert str(err.value) == f"study.toml: {message}"


def test_the_refusal_names_the_valid_range_of_the_swept_input_at_the_failing_case(tmp_path):
    r = run_cli("run", _study(tmp_path, "my-limits", ALL_N), "--dry-run")
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr == (
        'my-limits.toml: inputs.a: rule "rest" gives a = 2.16952 at or above the pole bound '
        "2.16228 for t_s = 2.5, n = 16 (2 of 6 cases; first: case 5); at this case n must be "
        "<= 15.0766 (bisected along inputs.n)\n")
    # the bound: a case there is valid; one step of its last digit beyond is not
    at = parse_study(tomllib.loads(SWEEP.format(name="s", n=[15.0766], grid="")))
    assert at.cases()["a"].iloc[0] < pole_bound(2.5)
    with pytest.raises(StudyError):
        parse_study(tomllib.loads(SWEEP.format(name="s", n=[15.0767], grid="")))


@settings(max_examples=25, deadline=None)
@given(t_s=st.floats(1.2, 20.0), top=st.floats(1.5, 40.0))
def test_the_bound_printed_is_valid_and_the_next_digit_beyond_is_not(t_s, top):
    """Over a sweep of n with the rest rule, the refusal's bound n* is where
    t_s - ln t_s / ln n* meets the pole bound (less its margin): n* itself is a valid case and
    n* one unit of its last printed digit higher is not."""
    n_star = math.exp(math.log(t_s) / (t_s - float(pole_bound(t_s))))  # the bound itself
    grid = [1.05, *np.geomspace(1.1, max(top, 1.2) * n_star, 5).tolist()]
    text = SWEEP.replace("t_s = 2.5", f"t_s = {t_s!r}")
    data = tomllib.loads(text.format(name="s", n=grid, grid=""))
    try:
        parse_study(data)
        return  # no case outside (a grid that stays below n*)
    except StudyError as err:
        line = str(err)
    m = re.search(r"n must be (<=?) ([0-9.e+-]+) \(bisected along inputs\.n\)", line)
    if not any(parse_ok(text, [v]) for v in grid):  # no valid value on the axis: no bound
        assert m is None, line
        return
    assert m, line
    bound = float(m[2])
    if m[1] == "<":  # the 6-digit boundary itself is outside, the case 1e-8 below it valid
        assert not parse_ok(text, [bound]) and parse_ok(text, [bound * (1 - 1e-8)]), line
    else:
        digits = len(m[2].replace(".", "").lstrip("0").split("e")[0])
        step = 10.0 ** (math.floor(math.log10(bound)) - digits + 1)
        assert parse_ok(text, [bound]), line
        assert not parse_ok(text, [bound + step]), line
    assert bound == pytest.approx(n_star, rel=1e-5)


def parse_ok(text, n) -> bool:
    try:
        parse_study(tomllib.loads(text.format(name="s", n=n, grid="")))
    except StudyError:
        return False
    return True


def _report(cwd, *args):
    """``python -m pipeline report`` in ``cwd`` (this checkout's package)."""
    return subprocess.run([sys.executable, "-m", "pipeline", "report", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "CI": "1"})


def test_report_names_the_study_file_of_the_run_not_a_guess_in_studies(tmp_path):
    (tmp_path / "elsewhere.toml").write_text(SWEEP.format(name="my-limits", n=ALL_N, grid=""))
    r = _report(tmp_path, "my-limits")
    assert r.returncode == 2
    assert r.stderr == ("error: data/my-limits: no such run directory (run `python -m pipeline run "
                        "elsewhere.toml` first)\n")
    r = _report(tmp_path, "other-name")
    assert r.returncode == 2
    assert "studies/other-name.toml" not in r.stderr
    assert r.stderr == ("error: data/other-name: no such run directory (run `python -m pipeline run "
                        "STUDY.toml` first, with the study file whose name is 'other-name')\n")


def test_a_run_without_results_names_the_study_file_its_manifest_records(tmp_path):
    sub = tmp_path / "mine"
    sub.mkdir()
    study = _study(sub, "my-limits", VALID_N)
    r = run_cli("run", study, "--data", tmp_path / "run", "--workers", "1", "--no-recordings")
    assert r.returncode == 0, r.stderr
    for f in (tmp_path / "run" / "results.parquet").iterdir():
        f.unlink()
    with pytest.raises(Exception, match=re.escape(f"run `python -m pipeline run {study}` first")):
        load_run(tmp_path / "run")


def test_a_study_of_several_via_points_skips_the_cases_whose_via_points_are_outside(tmp_path):
    text = (ROOT / "studies" / "multi-via.toml").read_text().replace(
        'name = "multi-via"', 'name = "mv-skip"').replace("stop = 0.4", "stop = 5.0")
    data = tomllib.loads(text.split("[baselines]")[0])
    with pytest.raises(StudyError, match=r"via_points\.a_v\[1\]: a_v\[1\] = 2\.3.* is outside the "
                                         r"domain: a_v\[1\] < 1\.52982 .*\(3 of 5 cases; first: case 3\)"):
        parse_study(data)
    study = parse_study(data, invalid="skip")
    cases = study.cases()
    assert study.n_invalid == 3
    assert cases["invalid"].ne("").tolist() == [False, False, True, True, True]
    assert cases["invalid"].iloc[4] == ("via_points.a_v[1]: a_v[1] = 5.0 is outside the domain: "
                                        "a_v[1] < 1.52982 (the pole bound for t_v[1] = 1.6)")


def test_a_chunk_that_fails_keeps_its_invalid_cases_invalid_and_the_shards_one_schema():
    from pipeline.run.cases import solve_chunk
    from pipeline.run.runner import _failed_rows

    study = parse_study(tomllib.loads(SWEEP.format(name="s", n=ALL_N, grid="")), invalid="skip")
    cases = study.cases()
    failed = _failed_rows(cases, "RuntimeError: worker died", study)
    solved = solve_chunk(cases, study.baselines, None, study.kind)
    assert list(failed.columns) == list(solved.columns)
    assert "invalid" not in failed.columns
    assert failed["status"].tolist() == ["failed"] * 4 + ["invalid"] * 2
    assert failed["message"].tolist() == solved["message"].where(
        solved["status"] == "invalid", "RuntimeError: worker died").tolist()
    assert dict(failed.dtypes) == dict(solved.dtypes)
