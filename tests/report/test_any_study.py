"""The report of any study shape compares the homotopy with its baselines: a label-less list of
cases without an ``[inputs]`` table and a 1-D sweep, run through the CLI with toppra, the exact
optimum and ruckig, rendered in a real headless Chromium."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.baselines.result import TRUSTED
from pipeline.core.domain import INPUTS, domain_violations, pole_bound
from pipeline.study import load_study
from tests.support import browser, runs

BASELINES = ("toppra_path", "optimal_path", "ruckig")
FLAGS = "[baselines]\n" + "".join(f"{b} = true\n" for b in BASELINES)


def random_cases(k: int, seed: int) -> list[dict]:
    """``k`` random valid via-point cases (checked against the model's domain)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < k:
        t_s = float(rng.uniform(1.0, 5.0))
        t_v = t_s * float(rng.uniform(0.25, 0.75))
        c = dict(q0=float(rng.uniform(-90, 90)), via=float(rng.uniform(-180, 180)),
                 final=float(rng.uniform(-90, 90)), t_v=t_v, t_s=t_s,
                 n=float(np.exp(rng.uniform(np.log(1.5), np.log(60.0)))),
                 a=float(pole_bound(t_s)) - float(rng.uniform(0.2, 2.0)),
                 n_v=float(np.exp(rng.uniform(np.log(1.5), np.log(60.0)))),
                 a_v=float(pole_bound(t_v)) - float(rng.uniform(0.2, 2.0)))
        if not domain_violations(c["q0"], c["final"], c["t_s"], c["n"], c["a"], via=c["via"],
                                 t_v=c["t_v"], n_v=c["n_v"], a_v=c["a_v"]):
            out.append(c)
    return out


def list_study(name: str, cases: list[dict], report_cases=None) -> str:
    """A study of given cases in one zip group that sets every input (no ``[inputs]``)."""
    rows = "".join(f"{k} = [{', '.join(repr(c[k]) for c in cases)}]\n" for k in INPUTS)
    extra = "" if report_cases is None else (
        "[report]\ncases = [" + ", ".join(f'"{x}"' for x in report_cases) + "]\n")
    return f'name = "{name}"\n[zip.cases]\n{rows}[sampling]\nsamples = 101\n{FLAGS}{extra}'


def sweep_study(name: str, report_cases=None) -> str:
    extra = "" if report_cases is None else (
        "[report]\ncases = [" + ", ".join(f'"{x}"' for x in report_cases) + "]\n")
    return f"""\
name = "{name}"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 3.0
n = {{ start = 2.0, stop = 80.0, num = 9, log = true }}
a = 2.0
n_v = 1.91
a_v = "c1"
[sampling]
samples = 101
{FLAGS}{extra}"""


def run_and_report(tmp, name: str, text: str) -> dict:
    study = tmp / f"{name}.toml"
    study.write_text(text)
    r = runs.run_cli("run", study, "--data", tmp / "run", "--workers", "2", "--no-recordings")
    assert r.returncode == 0, r.stderr
    r = runs.run_cli("report", name, "--data", tmp / "run", "--out", tmp / "report")
    assert r.returncode == 0, r.stderr
    return {"study": study, "run": tmp / "run", "html": tmp / "report" / "index.html",
            "md": (tmp / "report" / "report.md").read_text(),
            "results": pd.read_parquet(tmp / "run" / "results.parquet")}


@pytest.fixture(scope="module")
def list_run(tmp_path_factory):
    return run_and_report(tmp_path_factory.mktemp("list"), "four-cases",
                          list_study("four-cases", random_cases(4, seed=11)))


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    (tmp / "probe.toml").write_text(sweep_study("sweep-nine"))
    named = load_study(tmp / "probe.toml").cases()["case_id"].iloc[2]  # n = 5.03: not picked
    out = run_and_report(tmp, "sweep-nine", sweep_study("sweep-nine", [named]))
    out["named"] = named
    return out


def rendered(html) -> dict:
    """The page in headless Chromium: console errors, tables (caption, header, rows) and
    figures (id, natural size, alt)."""
    from playwright.sync_api import sync_playwright

    messages, errors = [], []
    with sync_playwright() as p:
        chromium = browser.launch(p)
        try:
            page = chromium.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: messages.append((m.type, m.text)))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(html.as_uri(), wait_until="load")
            page.wait_for_function("Array.from(document.images).every(i => i.complete)")
            tables = page.eval_on_selector_all("table", """els => els.map(t => ({
                caption: t.caption ? t.caption.textContent : '',
                head: Array.from(t.tHead.rows[0].cells).map(c => c.textContent),
                rows: Array.from(t.tBodies[0].rows).map(r =>
                    Array.from(r.cells).map(c => c.textContent))}))""")
            figures = page.eval_on_selector_all("figure", """els => els.map(f => ({
                id: f.id, alt: f.querySelector('img').alt,
                w: f.querySelector('img').naturalWidth, h: f.querySelector('img').naturalHeight}))""")
            sections = page.eval_on_selector_all("section h2", "els => els.map(e => e.textContent)")
        finally:
            chromium.close()
    return {"console": [m for m in messages if m[0] == "error"] + errors, "tables": tables,
            "figures": figures, "sections": sections}


def number(cell: str) -> float:
    return math.nan if cell == "–" else float(cell)


def check_baseline_table(page: dict, results: pd.DataFrame) -> None:
    """The per-case table has every case, and per baseline its duration, t_s / T and status
    equal to the results table (ratios only where the duration is trusted)."""
    table = next(t for t in page["tables"] if t["caption"].startswith("Cases against each"))
    head = table["head"]
    for b in BASELINES:
        assert [f"{b} T (s)", f"{b} t_s / T", f"{b} status"] == head[head.index(f"{b} T (s)"):
                                                                    head.index(f"{b} T (s)") + 3]
    assert len(table["rows"]) == len(results)
    by_id = results.set_index("case_id")
    for row in table["rows"]:
        cell = dict(zip(head, row, strict=True))
        r = by_id.loc[cell["case_id"]]
        assert number(cell["t_s (s)"]) == pytest.approx(r["t_s"], rel=1e-5)
        for b in BASELINES:
            assert cell[f"{b} status"] == r[f"{b}_status"]
            trusted = r[f"{b}_status"] in TRUSTED
            assert trusted, (b, r[f"{b}_status"])  # these cases are all solved by every baseline
            assert number(cell[f"{b} T (s)"]) == pytest.approx(r[f"{b}_duration"], rel=1e-5)
            assert number(cell[f"{b} t_s / T"]) == pytest.approx(r[f"{b}_ratio"], rel=1e-5)


def comparison_figures(page: dict) -> list[str]:
    """Figures that draw the homotopy against the baselines."""
    return [f["id"] for f in page["figures"] if f["id"] in ("fig-ratio-histogram", "fig-sweep-ratios")
            or f["alt"].startswith("profiles of ")]


@pytest.mark.slow
def test_a_label_less_list_without_inputs_is_compared_case_by_case(list_run):
    results = list_run["results"]
    assert len(results) == 4 and results["status"].eq("exact").all()
    page = rendered(list_run["html"])
    assert not page["console"], page["console"]
    assert page["sections"][:3] == ["Overview", "Results", "Baselines"]
    assert all(f["w"] > 0 and f["h"] > 0 for f in page["figures"])
    check_baseline_table(page, results)
    # a small run: every case's profiles against the baselines, and the histogram
    figs = comparison_figures(page)
    assert len([f for f in figs if f.startswith("fig-case-")]) == 4 and len(figs) >= 5
    cases = next(t for t in page["tables"] if t["caption"].startswith("Cases: inputs"))
    assert cases["head"][:2] == ["case", "case_id"] and set(INPUTS) <= set(cases["head"])
    names = dict(zip(load_study(list_run["study"]).cases()["case_id"],
                     load_study(list_run["study"]).cases()["series"], strict=True))
    assert [names[r[1]] for r in cases["rows"]] == [r[0] for r in cases["rows"]]
    assert all(r[0].startswith("q0=") for r in cases["rows"])


@pytest.mark.slow
def test_a_sweep_is_plotted_against_its_axis_and_compared(sweep_run):
    results, md = sweep_run["results"], sweep_run["md"]
    assert len(results) == 9
    page = rendered(sweep_run["html"])
    assert not page["console"], page["console"]
    assert page["sections"][:3] == ["Overview", "Results", "Baselines"]
    check_baseline_table(page, results)
    ids = [f["id"] for f in page["figures"]]
    assert {"fig-sweep-metrics", "fig-sweep-ratios", "fig-ratio-histogram"} <= set(ids)
    assert "Log axis: the axis is log-spaced" in md
    # best, median, worst t_s / T against the exact optimum, and the case the study names
    ratio = results.set_index("case_id")["optimal_path_ratio"].sort_values()
    picks = [ratio.index[0], ratio.index[4], ratio.index[-1], sweep_run["named"]]
    drawn = [line for line in md.splitlines() if line.startswith("*") and "Case `" in line]
    assert [line.split("Case `")[1][:16] for line in drawn] == list(dict.fromkeys(picks))
    assert f"named in the study: `{sweep_run['named']}`" in md
    assert len(comparison_figures(page)) >= 3 + 2
    # the baselines section: trusted counts and min / median / max per baseline
    summary = next(t for t in page["tables"] if t["caption"].startswith("Baselines: trusted"))
    for row in summary["rows"]:
        r = results[f"{row[0]}_ratio"]
        assert row[2] == "9 of 9"
        assert [number(c) for c in row[3:6]] == pytest.approx(
            [r.min(), r.median(), r.max()], rel=1e-4)


def test_an_unknown_report_case_is_one_line_and_exit_2(tmp_path):
    study = tmp_path / "bad.toml"
    study.write_text(sweep_study("bad", ["n=3.172", "nonesuch"]))
    r = runs.run_cli("run", study, "--data", tmp_path / "run", "--no-recordings")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('bad.toml: report.cases[1]: "nonesuch" is not a '
                                                   "label, case id or series name"), lines
    assert not (tmp_path / "run").exists()
