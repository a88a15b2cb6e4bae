"""The report: real runs made through the CLI, both renderings, and a real headless browser."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipeline.report import ReportError, build_report, markdown_table
from tests.support import browser, runs
from tests.support.runs import fig8_map

ROOT = Path(__file__).resolve().parents[2]
PAPER_FIGURES = ["fig1", "fig2", "fig3", "fig4", "fig6", "fig8", "fig9"]
PAPER_SECTIONS = ["Overview", "Reproduction of the article", "The article's figures", "Results",
                  "Baselines", "Convergence of the fixed-point iteration", "Opening the recordings"]

SWEEP = fig8_map("mini-sweep", 4, 3, baselines=("williams", "toppra_path", "optimal_path"))


def run_cli(*args, timeout=600):
    r = runs.run_cli(*args, timeout=timeout)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def paper_report(tmp_path_factory):
    """The paper study run through the CLI (with recordings), and its report."""
    tmp = tmp_path_factory.mktemp("paper")
    run_cli("run", ROOT / "studies" / "paper.toml", "--data", tmp / "paper", "--workers", "2")
    paths = build_report(tmp / "paper", tmp / "report")
    return tmp, paths


@pytest.fixture(scope="module")
def sweep_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    study = tmp / "mini-sweep.toml"
    study.write_text(SWEEP)
    run_cli("run", study, "--data", tmp / "mini-sweep", "--workers", "2", "--no-recordings")
    return tmp, build_report(tmp / "mini-sweep", tmp / "report")


def _headings(md: str, level: int) -> list[str]:
    return re.findall(rf"^{'#' * level} (.+)$", md, flags=re.M)


def _md_images(md: str) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", md)


def _md_tables(md: str) -> int:
    return len(re.findall(r"^\|(?:---\|)+$", md, flags=re.M))


def test_paper_report_files_sections_and_figures(paper_report):
    tmp, paths = paper_report
    html, md = paths["html"].read_text(), paths["markdown"].read_text()
    assert paths["html"] == tmp / "report" / "index.html" and paths["markdown"].name == "report.md"
    # no sweep (no numeric axes); "Failures" only if a baseline failed
    assert [h for h in _headings(md, 2) if h != "Failures"] == PAPER_SECTIONS
    for title in PAPER_SECTIONS:
        assert f"<h2>{title}</h2>".replace("'", "&#x27;") in html
    for fig in PAPER_FIGURES:
        assert f"### Figure {fig[3:]} ({fig})" in md
        assert (tmp / "report" / "figures" / f"{fig}-profiles.png").stat().st_size > 10_000
        assert f"{fig}: homotopy against the baselines" in md
    images = _md_images(md)
    assert images == [f"figures/{f}-profiles.png" for f in PAPER_FIGURES] + [
        "figures/ratio-histogram.png", "figures/fixed-time-ratios.png",
        "figures/fixed-time-profiles.png", "figures/convergence-traces.png",
        "figures/iterations-vs-r.png"]
    assert sorted(p.name for p in (tmp / "report" / "figures").iterdir()) == sorted(
        Path(i).name for i in images)
    assert html.count('<img src="data:image/png;base64,') == len(images)
    assert html.count("<table>") == _md_tables(md)
    # a figure solved by the closed form and by the iteration is one case: one row in each
    # table of cases (the Results tables, the fixed-times one), its solvers in a column
    for fig in PAPER_FIGURES:
        rows = [line for line in md.splitlines() if line.startswith(f"| {fig} |")]
        assert len(rows) == 4, rows  # the matrix, the two Results tables, the fixed times
    assert "| status | solvers |" in md
    assert "| exact | closed-form exact, fixed-point converged |" in md
    assert "method=" not in md.split("## Results")[1].split("## Convergence")[0]
    assert "Trusted on 7 of 7 figures" in md and "14 cases" not in md.split("## Results")[1]
    # the case x baseline matrix opens Results: t_s / T of the time-optimal baselines and the
    # fixed-time ratios, a row per figure, the values the run's rows hold
    import pandas as pd

    results = md.split("## Results")[1]
    table = [line for line in results.split("**Cases × baselines")[1].split("\n\n")[1].splitlines()]
    assert results.index("**Cases × baselines") < results.index("| case | case_id |")
    assert table[0] == ("| case | williams t_s / T | toppra_path t_s / T | toppra_waypoints t_s / T "
                        "| optimal_path t_s / T | ruckig t_s / T | least_velocity \\|v\\| / least "
                        "| least_acceleration \\|a\\| / least | least_jerk \\|j\\| / least "
                        "| min_jerk ∫j² / spline's |")
    df = pd.read_parquet(tmp / "paper" / "results.parquet")
    closed = df[df["method"] == "closed-form"].set_index("label")
    rows = {line.split(" | ")[0][2:]: line.strip("| ").split(" | ") for line in table[2:]}
    assert list(rows) == PAPER_FIGURES
    for fig, cells_ in rows.items():
        for k, b in ((2, "toppra_path"), (5, "ruckig"), (6, "least_velocity")):
            assert float(cells_[k]) == pytest.approx(closed.loc[fig, f"{b}_ratio"], rel=1e-3)
        assert (cells_[8] == "unbounded") == (closed.loc[fig, "least_jerk_ratio"] == float("inf"))
    # the reproduction table, styled
    assert "Reproduction of the article's claims" in md
    assert md.count("| not reproduced |") >= 5 and "| reproduced |" in md
    assert html.count('<tr class="bad">') >= 5 and '<tr class="ok">' in html
    # provenance and the viewer commands
    assert "studies/paper.toml" in md and "sha256" in md
    assert f"python -m pipeline view paper --data {tmp / 'paper'}" in md
    assert f"rerun {tmp / 'paper' / 'recordings'}/*.rrd" in md


def test_html_is_self_contained(paper_report):
    html = paper_report[1]["html"].read_text()
    assert "<script" not in html
    for pattern in (r'src="(?!data:)', r'href="(?!#)', r"url\(", r"@import"):
        assert not re.search(pattern, html), pattern
    assert not [p for p in paper_report[1]["html"].parent.iterdir() if p.name.startswith(".")]


def test_sweep_report_heatmaps_and_best_tables(sweep_report):
    tmp, paths = sweep_report
    md = paths["markdown"].read_text()
    sections = _headings(md, 2)
    # no recordings, all exact, closed form only
    assert sections == ["Overview", "Results", "Sweeps", "Baselines"]
    assert "figures/sweep-heatmaps.png" in _md_images(md)
    assert "figures/ratio-histogram.png" in _md_images(md)
    assert "Heat maps over `n` × `a`" in md
    for title in ("least overshoot", "least peak |jerk|", "t_s / T* closest to 1",
                  "largest t_s / T*"):
        assert title in md.replace("\\|", "|")
    # each best-case table: 10 rows of the 12 cases, with case ids and the swept inputs
    best = md.split("least overshoot")[1].split("\n\n")[1].splitlines()
    assert best[0].startswith("| case_id | n | a |") and len(best) == 2 + 10
    html = paths["html"].read_text()
    # heat maps, the t_s / T histogram, best / median / worst profiles against the baselines
    assert _md_images(md) == ["figures/sweep-heatmaps.png", "figures/ratio-histogram.png",
                              *(f"figures/case-{k}-profiles.png" for k in (1, 2, 3))]
    assert html.count("<img") == 5


def test_sections_follow_the_stated_kind(sweep_report, tmp_path):
    import json
    import shutil

    from pipeline.report import load_run
    from pipeline.report.build import KIND_SECTIONS
    from pipeline.study import KINDS

    assert set(KIND_SECTIONS) == set(KINDS)
    tmp, _ = sweep_report
    assert load_run(tmp / "mini-sweep").kind == "sweep"  # the manifest's "kind"
    old = tmp_path / "old"
    shutil.copytree(tmp / "mini-sweep", old)
    manifest = json.loads((old / "manifest.json").read_text())
    del manifest["kind"]
    (old / "manifest.json").write_text(json.dumps(manifest))
    assert load_run(old).kind == "sweep"  # the re-parsed study's
    del manifest["study_text"]
    (old / "manifest.json").write_text(json.dumps(manifest))
    assert load_run(old).kind == "cases"  # an old run without either: read from its columns


def test_missing_run_dir_is_one_line(tmp_path):
    with pytest.raises(ReportError) as err:
        build_report(tmp_path / "nope", tmp_path / "out")
    assert "\n" not in str(err.value) and str(tmp_path / "nope") in str(err.value)
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "manifest.json").write_text('{"study": "half"}')
    # no study file named in the manifest, none called "half" here: no guessed path
    with pytest.raises(ReportError, match=r"half: no results\.parquet \(run `python -m pipeline "
                       r"run STUDY\.toml` first, with the study file whose name is 'half'\)$"):
        build_report(tmp_path / "half", tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written on failure


def test_markdown_table_escapes_cells():
    import pandas as pd

    t = markdown_table(pd.DataFrame({"a|b": ["x|y", "line\nbreak"]}))
    assert t.splitlines() == ["| a\\|b |", "|---|", "| x\\|y |", "| line break |"]


#: In the browser: each table wider than its block scrolled to its end, where its first cell,
#: the next one and its caption are then (the first column and the caption sticky, the rest
#: moved), whether the whole table is reachable, cells whose text is cut, headings with a
#: literal backtick or with code.
LAYOUT_JS = """() => {
  const blocks = Array.from(document.querySelectorAll('div.table'));
  const wide = blocks.filter(d => d.scrollWidth > d.clientWidth + 1).map(d => {
    const [first, second] = d.querySelector('tbody tr').children;
    const cap = d.querySelector('caption') || first;
    const x0 = first.getBoundingClientRect().left, s0 = second.getBoundingClientRect().left;
    const c0 = cap.getBoundingClientRect();
    d.scrollLeft = d.scrollWidth;
    const c1 = cap.getBoundingClientRect();
    const moved = {first: first.getBoundingClientRect().left - x0,
                   caption: c1.left - c0.left,
                   caption_out: c1.right - d.getBoundingClientRect().right,
                   second: second.getBoundingClientRect().left - s0, by: d.scrollLeft,
                   end: d.querySelector('table').getBoundingClientRect().right
                        - d.getBoundingClientRect().right};
    d.scrollLeft = 0;
    return moved;
  });
  return {wide, page: document.documentElement.scrollWidth - window.innerWidth,
          cut: Array.from(document.querySelectorAll('td,th'))
                 .filter(c => c.scrollWidth > c.clientWidth + 1).map(c => c.textContent),
          ticks: Array.from(document.querySelectorAll('h2,h3,nav'))
                   .filter(h => h.textContent.includes('`')).map(h => h.textContent),
          code: document.querySelectorAll('h3 code').length};
}"""


@pytest.mark.slow
def test_paper_report_in_a_real_browser(paper_report, tmp_path):
    from playwright.sync_api import sync_playwright

    tmp, paths = paper_report
    md = paths["markdown"].read_text()
    shots = browser.screenshot_dir(tmp_path)
    messages, errors = [], []
    with sync_playwright() as p:
        chromium = browser.launch(p)
        try:
            page = chromium.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: messages.append((m.type, m.text)))
            page.on("pageerror", lambda e: errors.append(str(e)))
            requests = []
            page.on("request", lambda r: requests.append(r.url))
            page.goto(paths["html"].as_uri(), wait_until="load")
            page.wait_for_function("Array.from(document.images).every(i => i.complete)")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.naturalWidth, e.naturalHeight])")
            tables = page.eval_on_selector_all("table", "els => els.length")
            sections = page.eval_on_selector_all("section h2", "els => els.map(e => e.textContent)")
            layout = page.evaluate(LAYOUT_JS)
            page_text = page.inner_text("body")
            page.screenshot(path=str(shots / "paper-report.png"), full_page=True)
        finally:
            chromium.close()
    assert not errors
    assert not [m for m in messages if m[0] == "error"], messages
    assert all(r.startswith(("file://", "data:")) for r in requests), requests
    assert len(images) == len(_md_images(md)) == len(PAPER_FIGURES) + 5
    assert all(w > 0 and h > 0 for w, h in images), images
    assert tables == _md_tables(md) >= 3 + len(PAPER_FIGURES)
    assert [s for s in sections if s != "Failures"] == PAPER_SECTIONS
    assert (shots / "paper-report.png").stat().st_size > 100_000
    # wide tables scroll inside their block (the page does not), the first column stays put
    # while the others move by the scroll, to the table's end; no number is cut ("9.703e+")
    assert layout["page"] <= 0 and len(layout["wide"]) >= 3, layout
    for t in layout["wide"]:
        assert abs(t["first"]) <= 1 and abs(t["second"] + t["by"]) <= 1 and t["by"] > 0, t
        assert abs(t["caption"]) <= 1 and t["caption_out"] <= 1, t  # the caption stays readable
        assert t["end"] <= 1, t
    assert not layout["cut"], layout["cut"]
    assert "9.703e+04" in md and "9.703e+04" in page_text
    # headings rendered: `williams` as code, no literal backticks
    assert not layout["ticks"] and layout["code"] >= 9, layout  # 9 baselines


def test_limits_first_report_compares_shortest_durations(tmp_path):
    study = tmp_path / "lim.toml"
    study.write_text(fig8_map("lim", 2, 1, baselines=("williams", "optimal_path"))
                     + "[limits]\nv_max = 200.0\na_max = 500.0\n")
    run_cli("run", study, "--data", tmp_path / "lim", "--no-recordings")
    paths = build_report(tmp_path / "lim", tmp_path / "rep")
    md = paths["markdown"].read_text()
    assert "## Limits-first durations" in md
    assert "homotopy (shortest t_s) (s)" in md and "williams (s)" in md


# ---------------------------------------------------------------- design and robot studies

DESIGN = """
name = "mini-design"
[inputs]
t_s = 3.0
[zip.figure]
label = ["Fig. 8", "Fig. 9"]
q0 = [30.0, 30.0]
via = [180.0, 180.0]
final = [120.0, 120.0]
t_v = [1.5, 1.5]
n = [81.7467, 5.0]
a = [2.4, 1.95]
n_v = [1.91, 5.0]
a_v = [0.8734, 0.5865]
[design]
continuity = ["C0", "C1"]
pareto = ["overshoot", "j_peak"]
front_size = 12
generations = 15
[baselines]
optimal_path = true
"""

ROBOT = """
name = "mini-panda"
robot = "panda"
[inputs]
t_v = 1.5
t_s = 3.0
[joints]
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
via = [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 0.785]
final = [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.785]
[design]
continuity = "C1"
rest = "v"
population = 6
generations = 10
"""


@pytest.fixture(scope="module")
def design_report(tmp_path_factory):
    """A small design study through the CLI (recordings on), and its report."""
    tmp = tmp_path_factory.mktemp("design")
    (tmp / "mini-design.toml").write_text(DESIGN)
    run_cli("run", tmp / "mini-design.toml", "--data", tmp / "run", "--workers", "2")
    return tmp, build_report(tmp / "run", tmp / "report")


def test_design_report_compares_designs_with_the_given_shapes(design_report):
    import pandas as pd

    from pipeline.recording import read_info, verify

    tmp, paths = design_report
    md = paths["markdown"].read_text()
    assert "Designs" in _headings(md, 2)
    assert "design-fronts" in " ".join(_md_images(md))
    df = pd.read_parquet(tmp / "run" / "results.parquet")
    assert set(df["role"]) == {"reference", "design", "front"}
    assert df.groupby("problem_id")["role"].apply(lambda r: (r == "reference").sum()).eq(1).all()
    assert df["status"].eq("exact").all()
    # the table says, per figure and continuity, whether a front point dominates the reference
    for label in ("Fig. 8", "Fig. 9"):
        rows = [line for line in md.splitlines() if line.startswith(f"| {label} | C")]
        assert rows and all(line.endswith(("| dominates |",)) or "none of " in line
                            for line in rows), rows
    fig9_c0 = [line for line in md.splitlines() if line.startswith("| Fig. 9 | C0 | C0 |")]
    assert len(fig9_c0) == 1 and fig9_c0[0].endswith("| dominates |"), fig9_c0
    # Fig. 9's reference (C0, no overshoot, peak jerk 1510) is beaten at C0 (article: 1394)
    fig9 = df[(df["label"] == "Fig. 9") & (df["design_continuity"] == "C0")]
    ref = fig9[fig9["role"] == "reference"].iloc[0]
    front = fig9[fig9["role"] == "front"]
    better = (front["overshoot"] <= ref["overshoot"] + 1e-9) & (front["j_peak"] < ref["j_peak"])
    assert better.any()
    # every designed row is in the recordings, with its info
    files = sorted((tmp / "run" / "recordings").glob("*.rrd"))
    verify(files)
    info = read_info(files)
    assert set(df["case_id"]) <= set(info)


@pytest.mark.slow
def test_design_report_in_a_real_browser(design_report):
    from playwright.sync_api import sync_playwright

    tmp, paths = design_report
    md = paths["markdown"].read_text()
    errors = []
    with sync_playwright() as p:
        chromium = browser.launch(p)
        try:
            page = chromium.new_page(viewport={"width": 1280, "height": 900})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(paths["html"].as_uri(), wait_until="load")
            page.wait_for_function("Array.from(document.images).every(i => i.complete)")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.naturalWidth, e.naturalHeight])")
            sections = page.eval_on_selector_all("section h2", "els => els.map(e => e.textContent)")
        finally:
            chromium.close()
    assert not errors
    assert "Designs" in sections
    assert len(images) == len(_md_images(md)) and all(w > 0 and h > 0 for w, h in images)


def test_robot_report_lists_every_joint_against_its_limits(tmp_path):
    import pandas as pd

    (tmp_path / "mini-panda.toml").write_text(ROBOT)
    run_cli("run", tmp_path / "mini-panda.toml", "--data", tmp_path / "run", "--no-recordings")
    md = build_report(tmp_path / "run", tmp_path / "rep")["markdown"].read_text()
    assert "Robot motions" in _headings(md, 2)
    assert any(name.startswith("figures/motion-") for name in _md_images(md))
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert list(df["joint_name"]) == [f"panda_joint{k}" for k in range(1, 8)]
    for j in range(1, 8):
        assert f"| panda_joint{j} |" in md
    assert (df["v_peak"] <= df["joint_v_max"]).all() and (df["a_peak"] <= df["joint_a_max"]).all()
    assert (df["robot_toppra_duration"] <= df["t_s"]).all()
    assert df["robot_toppra_status"].eq("ok").all()


def test_a_shortest_robot_motion_says_what_set_its_t_s(tmp_path):
    import pandas as pd

    from pipeline.report import load_run
    from pipeline.report.sections.robot import what_set_t_s

    study = tmp_path / "short-panda.toml"
    study.write_text(ROBOT.replace("mini-panda", "short-panda")
                     .replace('rest = "v"', 'rest = "v"\nminimize = "t_s"'))
    run_cli("run", study, "--data", tmp_path / "run", "--no-recordings")
    md = build_report(tmp_path / "run", tmp_path / "rep")["markdown"].read_text()
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    # the limits it reaches, by joint, with their ratios; not "slowest joint: ..."
    said = re.findall(r"(panda_joint\d)'s \|(\w)\| limit \(\|\w\|/\w_max = ([\d.]+)\)", md)
    assert said and "(slowest joint:" not in md, md
    for joint, d, ratio in said:
        row = df[df["joint_name"] == joint].iloc[0]
        assert row[f"{d}_peak"] / row[f"joint_{d}_max"] == pytest.approx(float(ratio), abs=1e-3)
        assert float(ratio) >= 0.999
    # no limit reached at t_v = 1.0x model time units: the rule did it, and the highest ratio
    run = load_run(tmp_path / "run")
    loose = run.df.assign(v_peak=run.df["v_peak"] * 0.5, a_peak=run.df["a_peak"] * 0.5,
                          j_peak=run.df["j_peak"] * 0.5, t_v=1.01, t_s=2.02)
    assert re.fullmatch(r"t_s set by the rule t_v > 1 in the model's time unit \(t_v = 1\.01 "
                        r"units of 1 s\); no joint limit reached \(highest: panda_joint\d's "
                        r"\|[vaj]\|/[vaj]_max = 0\.5\)", what_set_t_s(loose)), what_set_t_s(loose)
    given = pd.read_parquet(tmp_path / "run" / "results.parquet").assign(design_minimize="j_peak")
    assert what_set_t_s(given) == "t_s as given"
