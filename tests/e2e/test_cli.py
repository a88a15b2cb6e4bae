"""The command line: every failure a user can cause is one line with the error's exit code."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline import errors
from pipeline.cli import main
from tests.support import runs, startup
from tests.support.runs import FIG8_WAYPOINTS, ROOT, fig8_map, run_cli


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    study = d / "small.toml"
    study.write_text(fig8_map("small", 2, 2))
    out = d / "run"
    r = run_cli("run", study, "--data", out, "--workers", "1", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return out


def test_the_tests_cli_calls_fork_from_the_zygote_unless_an_import_time_variable_changes(
        monkeypatch):
    """tests/support/runs.py: pytest's own variables (``PYTEST_CURRENT_TEST`` changes with every
    test), ``CI`` and ``PIPELINE_*`` keep a call in the zygote; any other change, or a variable
    removed, gets a new interpreter (a zygote's child has its imports done already)."""
    assert set(runs.zygote_changes(dict(os.environ))) <= {"PYTEST_CURRENT_TEST"}
    assert runs.zygote_changes({**os.environ, "CI": "1", "PIPELINE_FAULT_CASE": "x"}) is not None
    assert runs.zygote_changes({**os.environ, "NUMBA_CPU_NAME": "generic"}) is None
    monkeypatch.delenv("PATH")
    assert runs.zygote_changes(dict(os.environ)) is None
    monkeypatch.undo()
    r = runs.run_cli("run", "/nonexistent.toml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr


def _one_line(r, code=2):
    assert r.returncode == code, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_view_web_on_a_busy_given_port_is_one_line_before_anything_starts(small_run):
    """Issue 23: the URL was printed, then Rerun's own error; now a given port that another
    process listens on is one line, exit 2, no command and no URL."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        for flag in ("--web-port", "--grpc-port"):
            r = run_cli("view", "small", "--data", small_run, "--web", "--print", flag, port)
            assert _one_line(r) == (f"error: {flag} {port}: the port is in use on 127.0.0.1 "
                                    f"(another viewer?): give another one, or omit {flag} for a "
                                    "free one")
            assert r.stdout == "" and "web viewer:" not in r.stderr


def test_view_of_an_unknown_case_id_is_one_line(small_run):
    line = _one_line(run_cli("view", "small", "--data", small_run, "--case", "0123456789abcdef",
                             "--print"))
    assert line.startswith("error: --case 0123456789abcdef: no such case")


def test_view_of_a_bad_query_is_one_line(small_run):
    line = _one_line(run_cli("view", "small", "--data", small_run, "--query", "no_such == 1",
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


# ---------------------------------------------------------------- issue 10, findings 14, 15, 17

BIG = """\
name = "{name}"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 3.0
n = {{ start = 2.0, stop = 80.0, num = 100, log = true }}
a = {{ start = 0.0, stop = 2.4, num = 100 }}
n_v = {{ start = 1.5, stop = 3.0, num = {num_v} }}
a_v = "c1"
"""


def _study(tmp_path, text, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _one_case(name="one", extra=""):
    return fig8_map(name, 1, 1).replace('[solver]\nmethod = ["closed-form"]\n', "") + extra


@pytest.mark.parametrize(("extra", "expected"), [
    ('[solver]\nmax_iter = 9223372036854775808\n',
     "s.toml: solver.max_iter: must be at most 1_000_000_000 (got 9_223_372_036_854_775_808)"),
    ('[solver]\nmax_iter = 1000000001\n', "s.toml: solver.max_iter: must be at most"),
], ids=["max_iter-int64", "max_iter"])
def test_integers_beyond_their_bound_are_one_line(tmp_path, extra, expected):
    study = _study(tmp_path, _one_case(extra=extra))
    out = tmp_path / "out"
    line = _one_line(run_cli("run", study, "--data", out, "--no-recordings"))
    assert line.startswith(expected), line
    assert not out.exists()


@pytest.mark.parametrize("samples", [9223372036854775808, 10**9, 100_001])
def test_samples_beyond_their_bound_are_one_line(tmp_path, samples):
    study = _study(tmp_path, _one_case().replace("samples = 51", f"samples = {samples}"))
    out = tmp_path / "out"
    line = _one_line(run_cli("run", study, "--data", out, "--no-recordings"))
    assert line == f"s.toml: sampling.samples: must be at most 100_000 (got {samples:_})"
    assert not out.exists()


def test_a_long_study_name_is_one_line_and_writes_nothing(tmp_path):
    name = "a" * 300
    study = _study(tmp_path, _one_case(name))
    data = ROOT / "data"

    def state():
        return data.is_dir() and sorted(p.name for p in data.iterdir())

    before = state()
    line = _one_line(run_cli("run", study, "--no-recordings", "--workers", "1"))
    assert line == f's.toml: name: "{"a" * 40}..." is too long (300 characters): at most 100'
    assert state() == before  # no data/ made, nothing in it


def test_via_none_with_via_inputs_is_one_line(tmp_path):
    text = _one_case().replace("via = 180.0", 'via = "none"')
    line = _one_line(run_cli("run", _study(tmp_path, text), "--data", tmp_path / "out"))
    assert line == ('s.toml: inputs.via: via = "none" (point to point) but t_v, n_v, a_v are '
                    "given: remove them, or give a via point")
    assert not (tmp_path / "out").exists()


def _damaged(run: Path, tmp_path: Path, pattern: str) -> Path:
    copy = tmp_path / "damaged"
    shutil.copytree(run, copy)
    (victim,) = copy.glob(pattern)
    victim.write_bytes(victim.read_bytes()[:1000])
    return copy


@pytest.mark.parametrize("select", [[], ["--query", "status == 'exact'"], ["--best", "overshoot"]])
def test_view_of_a_truncated_recording_is_one_line(small_run, tmp_path, select):
    run = _damaged(small_run, tmp_path, "recordings/chunk-*.rrd")
    line = _one_line(run_cli("view", "small", "--data", run, *select, "--print"))
    assert line.startswith("error: cannot read recording ") and "chunk-00000.rrd" in line
    assert not (run / "views").exists()


@pytest.mark.parametrize("select", [["--query", "status == 'exact'"], ["--best", "overshoot"],
                                    ["--case", "0123456789abcdef"]])
def test_view_of_a_truncated_shard_is_one_line(small_run, tmp_path, select):
    run = _damaged(small_run, tmp_path, "results.parquet/chunk-*.parquet")
    line = _one_line(run_cli("view", "small", "--data", run, *select, "--print"))
    assert line.startswith(f"error: {run / 'results.parquet'}: unreadable: "), line
    assert not (run / "views").exists()


def test_view_of_a_query_matching_nothing_is_one_line(small_run):
    before = sorted(small_run.rglob("*"))
    line = _one_line(run_cli("view", "small", "--data", small_run, "--query", "status == 'nope'",
                             "--print"))
    assert line == (f"error: --query \"status == 'nope'\": no case matches (4 cases in "
                    f"{small_run / 'results.parquet'})")
    assert sorted(small_run.rglob("*")) == before


@pytest.mark.parametrize("command", ["report", "view"])
@pytest.mark.parametrize("kind", ["relative", "absolute"])
def test_a_name_that_is_a_path_is_refused(small_run, tmp_path, command, kind):
    name = "../" + small_run.name if kind == "relative" else str(small_run)
    before = sorted(small_run.rglob("*"))
    line = _one_line(run_cli(command, name, *(["--print"] if command == "view" else [])))
    assert line.startswith(f'error: NAME: "{name[:40]}') and "is not a valid name" in line
    assert sorted(small_run.rglob("*")) == before  # the report would have gone into the run
    assert not (ROOT / small_run.name).exists()


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return int(next(line for line in f if line.startswith("VmRSS")).split()[1])


def test_ctrl_c_while_a_large_grid_expands_is_one_line(tmp_path):
    study = _study(tmp_path, BIG.format(name="big", num_v=1000))  # 10^7 cases: ~20 s to expand
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "run", str(study), "--data",
                             str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while _rss_kb(proc.pid) < 400_000:  # past the imports: the grid's columns are being built
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["interrupted before the run started: nothing was written"]
    assert not out.exists()


def test_a_million_case_grid_dry_runs(tmp_path):
    study = _study(tmp_path, BIG.format(name="big", num_v=100))
    r = run_cli("run", study, "--dry-run", "--show", "3", timeout=120)
    assert r.returncode == 0, r.stderr
    assert "1000000 cases = inputs.n (100) x inputs.a (100) x inputs.n_v (100)" in r.stdout
    assert r.stderr == ""


def test_a_traceback_of_the_interpreter_alone_is_told_from_one_of_the_package():
    runpy_only = ('Traceback (most recent call last):\n  File "<frozen runpy>", line 189, in '
                  '_run_module_as_main\n  File "<frozen runpy>", line 112, in _get_module_details\n'
                  'KeyboardInterrupt\n')
    assert startup.before_the_package(runpy_only)
    ours = runpy_only.replace('  File "<frozen runpy>", line 112', '  File "/x/pipeline/cli.py", line 3')
    assert not startup.before_the_package(ours)
    assert not startup.before_the_package("interrupted: nothing was written\n")
    init = ROOT / "pipeline" / "__init__.py"
    first = runpy_only.replace('  File "<frozen runpy>", line 112',
                               f'  File "{init}", line {startup.handlers_line()}')
    assert startup.before_the_package(first)
    assert not startup.before_the_package(first.replace(f"line {startup.handlers_line()}",
                                                 f"line {startup.handlers_line() + 1}"))


def test_a_keyboard_interrupt_that_site_py_swallowed_is_told_from_other_faults(tmp_path):
    """The real site.py's report of a .pth line that raised: a RuntimeError wrapping a
    KeyboardInterrupt (what ``__set_name__`` makes of it) is a swallowed signal, and is cut from
    stderr; a fault of another kind is left as it is."""
    def stderr_with(raise_: str) -> str:
        (tmp_path / "x.pth").write_text(f"import sys; exec({raise_!r})\n")
        code = f"import site, sys; site.addsitedir({str(tmp_path)!r}); print('ours', file=sys.stderr)"
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              check=True).stderr

    wrapped = stderr_with("try:\n raise KeyboardInterrupt\nexcept BaseException as e:\n"
                          " raise RuntimeError('Error calling __set_name__') from e")
    assert wrapped.startswith("Error processing line 1 of ") and "KeyboardInterrupt" in wrapped
    assert startup.site_swallowed(wrapped) == (True, "ours\n")
    other = stderr_with("raise ValueError('KeyboardInterrupt is only named here')")
    assert startup.site_swallowed(other) == (False, other)
    assert startup.site_swallowed("ours\n") == (False, "ours\n")


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.0, 0.01, 0.02, 0.03, 0.05, 0.08, 0.15, 0.3, 0.5, 0.8])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay):
    """A Ctrl-C at any moment of start-up (imports, study loading, the pool starting) is one
    line and exit 130, never a traceback (before Python handles SIGINT, or while it imports
    site.py, the interpreter's own behaviour is all there is)."""
    study = tmp_path / "small.toml"
    study.write_text(fig8_map("small", 2, 2))
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "run", str(study), "--data",
                             str(tmp_path / "out"), "--workers", "1"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**__import__("os").environ, "CI": "1"})
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    _, err = startup.site_swallowed(err)  # then the command runs on, as if no signal had come
    if err.startswith(startup.FATAL_AT_INIT):
        # the interpreter's own initialisation (init_sys_streams, init_import_site: site.py),
        # before any code of this package runs; seen at 0.01 s on a loaded machine
        return
    if startup.before_the_package(err):
        assert proc.returncode == -signal.SIGINT, err
        return
    assert "Traceback" not in err, err
    if proc.returncode == 0:  # finished before the signal
        return
    # death by SIGINT is what a shell reports as 130 too: CPython ends that way when the signal
    # comes before its handler is installed or during its own teardown after the run
    assert proc.returncode in (130, -signal.SIGINT), err
    lines = [line for line in err.strip().splitlines() if line.startswith("interrupted")]
    assert len(lines) <= 1 and (lines or proc.returncode == -signal.SIGINT), err
    assert all(line.startswith(("interrupted", "small: ")) or "cases/s" in line
               for line in err.strip().splitlines()), err


def test_help_lists_every_exit_code_the_errors_use(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    codes = {cls.exit_code for cls in vars(errors).values()
             if isinstance(cls, type) and issubclass(cls, errors.PipelineError)}
    for code in {*codes, 130, 143}:
        assert f" {code} " in text.split("exit codes:")[1] + " ", (code, text)


def test_view_web_takes_free_ports_or_the_given_ones_and_prints_the_url(small_run):
    """Two web viewers at once do not collide: each gets free ports (the defaults 9090/9876
    are the first one's), shown in the command and the URL; given ports are used as given."""

    r = run_cli("view", "small", "--data", small_run, "--web", "--print")
    assert r.returncode == 0, r.stderr
    assert ".rrd --serve-web" in r.stdout  # --print: a command that opens the files itself
    web, grpc = map(int, re.search(r"--web-viewer-port (\d+) --port (\d+)", r.stdout).groups())
    assert web != grpc and f"127.0.0.1:{web}/?url=" in r.stderr and f"%3A{grpc}%2F" in r.stderr
    r = run_cli("view", "small", "--data", small_run, "--web", "--print", "--web-port", "9191",
                "--grpc-port", "9292")
    assert r.returncode == 0 and "--web-viewer-port 9191 --port 9292" in r.stdout, r.stderr
    assert "--web-port 9191: only with --web" in _one_line(
        run_cli("view", "small", "--data", small_run, "--print", "--web-port", "9191"))
    assert "must differ" in _one_line(run_cli("view", "small", "--data", small_run, "--web",
                                              "--print", "--web-port", "9191", "--grpc-port", "9191"))


@pytest.mark.parametrize("make", ["device", "fifo", "huge", "binary"])
def test_a_study_file_that_is_not_a_small_text_file_is_one_line(tmp_path, make):
    """``run /dev/zero`` read until a MemoryError; a FIFO would wait for a writer."""
    if make == "device":
        path, expected = Path("/dev/zero"), "zero: file: not a regular file"
    elif make == "fifo":
        path, expected = tmp_path / "pipe.toml", "pipe.toml: file: not a regular file"
        os.mkfifo(path)
        # opening a FIFO waits for a writer: one is there, writing nothing
        writer = subprocess.Popen(["sh", "-c", f"sleep 5 > {path}"])
    elif make == "huge":
        path, expected = tmp_path / "huge.toml", "huge.toml: file: larger than 1048576 bytes"
        path.write_text(fig8_map("huge", 2, 2) + "#" * (1 << 20) + "\n")
    else:
        path, expected = tmp_path / "bin.toml", "bin.toml: file: not UTF-8 text (byte 8)"
        path.write_bytes(b'name = "\xff"\n')
    try:
        line = _one_line(run_cli("run", path, "--data", tmp_path / "out", timeout=60))
    finally:
        if make == "fifo":
            writer.kill()
            writer.wait()
    assert line.startswith(expected), line
    assert not (tmp_path / "out").exists()


ONE_DESIGN = 'name = "one-design"\n' + FIG8_WAYPOINTS + """\
n = 5.0
a = 1.95
n_v = 5.0
a_v = 0.5865
[design]
continuity = "C1"
minimize = "j_peak"
population = 6
generations = 4
"""


def _last_run_line(r, name):
    """The run's line that counts what it ran (the verdict lines come after it)."""
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line.startswith(f"{name}: ")]
    return re.sub(r" in \d+\.\d s -> .*$", "", lines[0])


def test_the_run_s_last_line_counts_what_it_ran_in_the_study_s_terms_singulars_right(tmp_path):
    one = _study(tmp_path, fig8_map("one", 1, 1), "one.toml")
    r = run_cli("run", one, "--data", tmp_path / "one", "--no-recordings", "--workers", "1")
    assert _last_run_line(r, "one") == "one: 1 case (1 exact)"
    assert r.stderr.splitlines()[0] == "one: 1 case in 1 chunk of 8; 1 worker (process)"
    assert r.stdout.splitlines()[0].endswith(f"-> {tmp_path / 'one'}")
    two = _study(tmp_path, fig8_map("two", 2, 1, methods=("closed-form", "fixed-point")),
                 "two.toml")
    r = run_cli("run", two, "--data", tmp_path / "two", "--no-recordings")
    line = _last_run_line(r, "two")
    assert re.fullmatch(r"two: 2 cases -> 4 rows: 2 closed-form, 2 fixed-point; "
                        r"(2 exact, 2 converged|2 converged, 2 exact|[34] exact(, 1 converged)?)",
                        line), line
    # the verdicts count each case once, named without its solver
    verdicts = r.stdout.splitlines()[1:]
    assert verdicts and all("method=" not in v for v in verdicts), verdicts
    counts = [int(n) for v in verdicts for n in re.findall(r"on (?:\d+ of )?(\d+) cases?", v)]
    assert counts and max(counts) == 2, verdicts
    design = _study(tmp_path, ONE_DESIGN, "design.toml")
    r = run_cli("run", design, "--data", tmp_path / "design", "--no-recordings")
    line = _last_run_line(r, "one-design")
    # one goal: no front; the roles' words singular
    assert line == "one-design: 1 problem -> 2 rows: 1 design, 1 reference; 2 exact"
