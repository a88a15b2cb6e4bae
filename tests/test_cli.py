"""The command line: every failure a user can cause is one line with the error's exit code."""

from __future__ import annotations

import pytest

from pipeline import errors
from pipeline.cli import main
from tests.runs import fig8_map, run_cli


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    study = d / "small.toml"
    study.write_text(fig8_map("small", 2, 2))
    out = d / "run"
    r = run_cli("run", study, "--out", out, "--workers", "1", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return out


def _one_line(r, code=2):
    assert r.returncode == code, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_view_of_an_unknown_case_id_is_one_line(small_run):
    line = _one_line(run_cli("view", "small", "--out", small_run, "--case", "0123456789abcdef",
                             "--print"))
    assert line.startswith("error: --case 0123456789abcdef: no such case")


def test_view_of_a_bad_query_is_one_line(small_run):
    line = _one_line(run_cli("view", "small", "--out", small_run, "--query", "no_such == 1",
                             "--print"))
    assert "--query" in line


def test_report_of_a_missing_run_is_one_line(tmp_path):
    line = _one_line(run_cli("report", "nothing", "--data", tmp_path / "none",
                             "--out", tmp_path / "rep"))
    assert "no such run directory" in line
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("cls", [c for c in vars(errors).values()
                                 if isinstance(c, type) and issubclass(c, errors.PipelineError)])
def test_every_error_exits_with_its_code_and_one_line_per_problem(cls, monkeypatch, capsys):
    err = cls(["a.toml: x: bad", "a.toml: y: worse"]) if cls is errors.StudyError else (
        cls("n", 0.5, "n > 1") if cls is errors.DomainError else cls("it went wrong"))

    def fail(args):
        raise err

    monkeypatch.setattr("pipeline.cli._paper", fail)
    parser_code = main(["paper"])
    assert parser_code == err.exit_code
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [err.prefix + line for line in err.lines()]
    assert all("Traceback" not in line for line in lines)
