"""The docs are the code's: README's library snippets run (doctest), its commands, options,
studies and example error exist, its table of the paper study is a real run's, and the worked
examples of docs/model.md are what the code computes."""

from __future__ import annotations

import doctest
import math
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import solve
from pipeline.core import model, shapes
from pipeline.core.domain import pole_bound
from pipeline.study.load import parse_study
from tests.support import runs

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", ROOT / "NOTES.md", *sorted((ROOT / "docs").glob("*.md"))]
#: The HTML comment that marks the next code block as not runnable (say why next to it).
NOT_RUN = "<!-- not run"
#: Shown values are rounded in the snippets (the same digits on any CPU): no NUMBER option.
OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _blocks(path: Path, language: str) -> list[tuple[int, str, bool]]:
    """Each fenced block of ``language`` in ``path``: (line of its fence, its text, to run)."""
    lines = path.read_text().split("\n")
    blocks, i = [], 0
    while i < len(lines):
        if lines[i].strip() == f"```{language}":
            end = next(j for j in range(i + 1, len(lines)) if lines[j].strip() == "```")
            before = next((lines[j] for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            blocks.append((i + 1, "\n".join(lines[i + 1:end]) + "\n",
                           not before.strip().startswith(NOT_RUN)))
            i = end
        i += 1
    return blocks


PYTHON_BLOCKS = [pytest.param(path, line, text, id=f"{path.name}-{k}")  # ids stable under edits
                 for path in DOCS
                 for k, (line, text, run) in enumerate(_blocks(path, "python"), 1) if run]


def test_the_readme_has_library_snippets_to_check():
    assert len([p for p in PYTHON_BLOCKS if p.values[0].name == "README.md"]) >= 2


@pytest.mark.parametrize(("path", "line", "text"), PYTHON_BLOCKS)
def test_every_python_snippet_of_the_docs_runs_and_prints_what_it_shows(path, line, text):
    """A block of ``>>>`` lines is a doctest (its shown values are checked); any other block
    must run without an error."""
    name = f"{path.name}:{line}"
    if ">>>" not in text:
        exec(compile(text, name, "exec"), {"__name__": "__readme__"})
        return
    test = doctest.DocTestParser().get_doctest(text, {"__name__": "__readme__"}, name,
                                               str(path), line)
    out: list[str] = []
    result = doctest.DocTestRunner(optionflags=OPTIONS).run(test, out=out.append)
    assert result.failed == 0, "".join(out)


# ---- the commands ------------------------------------------------------------------------

def _code_spans(text: str) -> list[str]:
    """Every command the text shows: lines of ```sh blocks and inline code spans."""
    sh = [line.split("#")[0] for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S)
          for line in block.splitlines()]
    inline = re.findall(r"(?<!`)`([^`\n]+)`(?!`)", re.sub(r"```.*?```", "", text, flags=re.S))
    return sh + inline


def _pipeline_commands(text: str) -> list[tuple[str, list[str]]]:
    """(subcommand, its options) of every ``python -m pipeline <cmd> ...`` in the text."""
    found = []
    for span in _code_spans(text):
        for m in re.finditer(r"python -m pipeline (\w+)([^;|&]*)", span):
            found.append((m.group(1), re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", m.group(2))))
    return found


def _help(*args: str) -> str:
    r = runs.run_cli(*args, "--help", timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.fixture(scope="module")
def cli_help() -> dict[str, str]:
    """``python -m pipeline <cmd> --help`` of every subcommand the top-level help lists."""
    top = _help()
    names = re.findall(r"^ {4}(\w+) ", top, flags=re.M)
    assert {"paper", "run", "report", "view"} <= set(names), top
    return {name: _help(name) for name in names}


def _options(help_text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", help_text))


def test_every_pipeline_command_and_option_the_readme_names_exists(cli_help):
    text = (ROOT / "README.md").read_text()
    commands = _pipeline_commands(text)
    assert len(commands) >= 10
    missing = [f"python -m pipeline {cmd} {opt}" for cmd, opts in commands
               for opt in ([] if cmd in cli_help else ["(no such command)"]) + [
                   o for o in opts if cmd in cli_help and o not in _options(cli_help[cmd])]]
    assert not missing, missing
    # an option named in the prose alone (`--data`, `--web-port`) is some command's option
    every = set().union(*map(_options, cli_help.values()))
    prose = {o for span in _code_spans(text) for o in re.findall(r"^(--[a-z][a-z-]*)$", span)}
    assert prose and not prose - every, sorted(prose - every)


def test_every_study_file_and_nox_session_the_readme_names_exists():
    text = (ROOT / "README.md").read_text()
    studies = set(re.findall(r"(?<![\w/.-])(studies/[\w.-]+\.toml)", text))
    shipped = re.search(r"^Shipped: (.*?)\n\n", text, flags=re.S | re.M).group(1)
    named = {f"studies/{m}" for m in re.findall(r"`([\w-]+\.toml)`", shipped)}
    assert len(named) >= 8, named
    missing = sorted(s for s in studies | named if not (ROOT / s).is_file())
    assert studies and not missing, missing
    sessions = set(re.findall(r"nox -s (\w+)", text))
    defined = set(re.findall(r"@nox\.session[^\n]*\ndef (\w+)\(", (ROOT / "noxfile.py").read_text()))
    assert {"paper", "tests", "bench"} <= sessions and not sessions - defined, sessions - defined


# ---- the table "What the paper study finds" ---------------------------------------------

#: README's columns: (header, the baseline whose t_s / T fills it).
PAPER_COLUMNS = [("Williams", "williams"), ("toppra (same path)", "toppra_path"),
                 ("exact optimum (same path)", "optimal_path"),
                 ("toppra (waypoints)", "toppra_waypoints"), ("ruckig (via state free)", "ruckig")]


def _readme_table(heading: str, index: int = 0) -> list[list[str]]:
    """The ``index``-th Markdown table after ``## heading`` (in its section), header row first,
    cells stripped."""
    section = (ROOT / "README.md").read_text().split(f"## {heading}\n", 1)[1].split("\n## ")[0]
    rows, lines = [], section.split("\n")
    starts = [i for i, line in enumerate(lines)
              if line.startswith("|") and (i == 0 or not lines[i - 1].startswith("|"))]
    start = starts[index]
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        if not re.fullmatch(r"\|(?:-+\|)+", line):
            rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


def _ratio(row: pd.Series, baseline: str) -> str:
    """t_s / T as the README prints it: three decimals, "-" where the baseline has none."""
    status = row[f"{baseline}_status"]
    if status.startswith("n/a"):
        return "-"
    assert status == "ok", (row["label"], baseline, status)
    return f"{row[f'{baseline}_ratio']:.3f}"


#: The second table: each figure's peaks against the fixed-time bounds, and the spline.
FIXED_COLUMNS = ["figure", "at t_v, at t_s", "peak v / least (ratio)", "peak a / least (ratio)",
                 "peak j / least (ratio)", "min-jerk spline: peak v, a, j"]
_JUMPS = {"least_acceleration": "v jumps at t_v", "least_jerk": "a jumps at t_v"}


def _bound_cell(row: pd.Series, metric: str, baseline: str) -> str:
    """``peak / bound (ratio x)`` as the README prints it; a homotopy outside the bound's class
    (its ratio inf) has an unbounded peak: ``unbounded (why) / bound``."""
    assert row[f"{baseline}_status"] == "ok", (row["label"], baseline, row[f"{baseline}_status"])
    bound, ratio = row[f"{baseline}_bound"], row[f"{baseline}_ratio"]
    if np.isinf(ratio):
        return f"unbounded ({_JUMPS[baseline]}) / {bound:,.1f}"
    return f"{row[metric]:,.1f} / {bound:,.1f} ({ratio:.2f}x)"


def fixed_times_rows(closed: pd.DataFrame) -> list[list[str]]:
    """The README's second paper table from a run's closed-form rows (indexed by label)."""
    rows = []
    for label, row in closed.iterrows():
        figure = label.removeprefix("fig")
        p2p = row["via"] != row["via"]
        state = "moving" if abs(row["v_end"]) > 1e-6 * row["v_peak"] else "at rest"
        rows.append([f"{figure} (point to point)" if p2p else figure,
                     f"{'-' if p2p else row['continuity']}, {state}",
                     *(_bound_cell(row, m, b) for m, b in (("v_peak", "least_velocity"),
                                                           ("a_peak", "least_acceleration"),
                                                           ("j_peak", "least_jerk"))),
                     ", ".join(f"{row[f'min_jerk_{m}_peak']:,.1f}" for m in "vaj")])
    return rows


@pytest.mark.slow
def test_the_readme_table_of_the_paper_study_is_a_real_run_of_studies_paper_toml(tmp_path):
    out = tmp_path / "paper"
    r = runs.run_cli("run", ROOT / "studies" / "paper.toml", "--data", out, "--no-recordings",
                     timeout=900)
    assert r.returncode == 0, r.stderr
    results = pd.read_parquet(out / "results.parquet")
    closed = results[results["method"] == "closed-form"].set_index("label")
    table = _readme_table("What the paper study finds")
    assert table[0] == ["figure"] + [header for header, _ in PAPER_COLUMNS]
    rows = []
    for label, row in closed.iterrows():
        figure = label.removeprefix("fig")
        name = f"{figure} (point to point)" if row["via"] != row["via"] else figure
        rows.append([name] + [_ratio(row, b) for _, b in PAPER_COLUMNS])
    assert table[1:] == rows
    fixed = _readme_table("What the paper study finds", 1)
    assert fixed[0] == FIXED_COLUMNS
    assert fixed[1:] == fixed_times_rows(closed)
    # the run's last lines, as the README shows them: every verdict line it prints is the run's
    verdicts = [line for line in r.stdout.splitlines() if line.startswith("paper: the homotopy")]
    shown = [line for _, text, _ in _blocks(ROOT / "README.md", "text")
             for line in text.splitlines() if line.startswith("paper: the homotopy")]
    assert shown and set(shown) <= set(verdicts), (shown, verdicts)


def test_the_readme_table_reader_reads_the_paper_table():
    table = _readme_table("What the paper study finds")
    assert len(table) == 8 and all(len(row) == len(PAPER_COLUMNS) + 1 for row in table)


def test_the_readme_error_example_is_the_error_the_cli_prints(tmp_path):
    """README's example of a one-line error, from a study with that bad input."""
    text = " ".join((ROOT / "README.md").read_text().split())
    shown = re.search(r"Errors are one line each \(`([^`]+)`\)", text).group(1)
    study = tmp_path / "study.toml"
    study.write_text('name = "x"\n[inputs]\nq0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\n'
                     't_s = 3.0\nn = 2.0\na = 2.8\nn_v = 1.91\na_v = 0.8734\n')
    r = subprocess.run([sys.executable, "-m", "pipeline", "run", "study.toml", "--dry-run"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2 and r.stderr.strip() == shown, (r.returncode, r.stderr)


def test_every_whole_study_the_readme_shows_loads():
    """A ```toml block with a ``name`` is a study file: it must load (fragments, such as the
    ``[design]`` table alone, are not studies)."""
    studies = [text for _, text, run in _blocks(ROOT / "README.md", "toml")
               if run and re.search(r"^name = ", text, flags=re.M)]
    assert studies
    for text in studies:
        assert len(parse_study(tomllib.loads(text)).cases()) > 0


# ---- docs/model.md's worked examples ----------------------------------------------------

def _shown(pattern: str) -> list[str]:
    """The numbers ``pattern``'s groups capture in docs/model.md (its text on one line)."""
    text = " ".join((ROOT / "docs" / "model.md").read_text().split())
    m = re.search(pattern, text)
    assert m, pattern
    return [g for g in m.groups()]


def _as_printed(value: float, shown: str) -> bool:
    """``value`` printed to the digits of ``shown`` (``3063.7``, ``5.6e34``, ``-427.96114``)."""
    mantissa, _, exponent = shown.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    step = 10.0 ** (int(exponent or 0) - decimals)
    return abs(value - float(shown)) <= 0.5 * step * (1 + 1e-9)


def _all_as_printed(values, shown) -> bool:
    return all(_as_printed(float(v), s) for v, s in zip(values, shown, strict=True))


def test_the_worked_examples_of_docs_model_md_are_the_codes():
    (r,) = _shown(r"`t_v = 1.8`, `t_s = 3`, `n = 50`, `a = 2.46`: `r = ([\d.]+)`")
    assert _as_printed(model.contraction_rate(1.8, 3.0, 50.0, 2.46), r)
    a_v, jump = _shown(r"log_1.91 1.5 = ([\d.]+)` \(the printed 0.8734 leaves a velocity jump "
                       r"of ([\d.e-]+) deg/s\)")
    assert _as_printed(shapes.c1_a_v(1.5, 1.91), a_v)
    fig8 = solve(30, 180, 120, 1.5, 3, 81.7467, 2.4, 1.91, 0.8734)
    assert _as_printed(float(fig8.evaluate(1.5, 1, side="right") - fig8.evaluate(1.5, 1)),
                       "-" + jump)
    n_v, c2_a_v, rest2_a = _shown(r"`n_v = e\^4 = ([\d.]+)`, `a_v = ([\d.]+)`; rest2 at "
                                  r"`t_s = 3`: `n = e`, `a = ([\d.]+)`")
    assert _all_as_printed((*shapes.c2_via_shape(1.5), shapes.rest2_shape(3.0)[1]),
                           (n_v, c2_a_v, rest2_a))
    bound, t1, t2 = _shown(r"`pole_bound\(3\) = ([\d.]+)` and `t \+ 3/t - 1 = 2.8` has the roots "
                           r"`t = ([\d.]+)` and `t = ([\d.]+)`")
    roots = sorted((3.8 + s * math.sqrt(3.8**2 - 12)) / 2 for s in (-1, 1))
    assert _all_as_printed((pole_bound(3.0), *roots), (bound, t1, t2))
    bases = _shown(r"`n_v < ([\d.e]+)` at `T = 1.05`, `([\d.e]+)` at 1.2, `([\d.]+)` at 1.5, "
                   r"`([\d.]+)` at 2, `([\d.]+)` at 3, `([\d.]+)` at 4")
    assert _all_as_printed([math.exp(shapes.max_slope_log_base(T))
                            for T in (1.05, 1.2, 1.5, 2.0, 3.0, 4.0)], bases)
    *S, r1, r2, r3, steps, predicted = _shown(
        r"give `S = ([-\d.]+), ([-\d.]+), ([-\d.]+)` and rates `([\d.]+), ([\d.]+), ([\d.]+)`; "
        r"the iteration converges in (\d+) steps \(predicted (\d+)\)")
    k3 = (30, [180, 90, 150], 120, [1, 2, 2.8], 4, 5, 1.5, [2.5, 3, 2], [0.3, 0.8, 1])
    exact, fixed = solve(*k3), solve(*k3, method="fixed-point")
    assert _all_as_printed([*exact.S_v, *exact.r], [*S, r1, r2, r3])
    assert (fixed.iterations, fixed.predicted_iterations) == (int(steps), int(predicted))
