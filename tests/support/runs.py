"""Running the real CLI on small studies, for the end-to-end tests."""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "example.toml"
#: The series sweep's cases (:func:`series_sweep`).
SWEEP_CASES = 9


#: Variables the package reads when a command runs (not when it is imported), and pytest's
#: own (``PYTEST_CURRENT_TEST`` changes with every test): a call whose environment differs
#: from the zygote's in these alone runs in a child of the zygote (:mod:`tests.support.zygote`).
RUNTIME_ENV = ("CI", "PIPELINE_", "PYTEST_")
#: The environment the zygote starts with: this process's when the tests were collected,
#: before any test changed it.
_ZYGOTE_ENV = dict(os.environ)


def run_cli(*args, env=None, timeout=600) -> subprocess.CompletedProcess:
    """``python -m pipeline ARGS`` in the repository root, output captured: in a process
    forked by this test process's zygote (its imports done once), or in a new interpreter
    when the call's environment (``os.environ`` and ``env``) sets or removes a variable that
    may be read at import time."""
    argv = [sys.executable, "-m", "pipeline", *map(str, args)]
    want = {**os.environ, **(env or {})}
    changed = zygote_changes(want)
    if changed is None:
        return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, env=want,
                              timeout=timeout)
    return _zygote().run(argv, changed, timeout)


def zygote_changes(env: dict) -> dict | None:
    """What a zygote's child sets in its environment to run in ``env``; None if ``env`` sets
    or removes a variable that may be read at import time (a new interpreter then)."""
    changed = {k: v for k, v in env.items() if _ZYGOTE_ENV.get(k) != v}
    if set(_ZYGOTE_ENV) - set(env) or any(not k.startswith(RUNTIME_ENV) for k in changed):
        return None
    return changed


class _Zygote:
    """The zygote process of this test process, started on first use (and again if it died)."""

    def __init__(self):
        self.proc = None

    def _start(self):
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.support.zygote"], cwd=ROOT,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=_ZYGOTE_ENV)
        ready = self.proc.stdout.readline()
        assert ready.strip() == '{"ready": true}', f"the zygote did not start: {ready!r}"

    def run(self, argv, env, timeout) -> subprocess.CompletedProcess:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        with tempfile.TemporaryDirectory(prefix="cli-") as tmp:
            out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
            self.proc.stdin.write(json.dumps({"argv": argv[3:], "env": env, "out": str(out),
                                              "err": str(err), "timeout": timeout}) + "\n")
            self.proc.stdin.flush()
            answer = json.loads(self.proc.stdout.readline() or '{"gone": true}')
            assert "gone" not in answer, "the zygote ended during a call"
            stdout, stderr = out.read_text(errors="replace"), err.read_text(errors="replace")
        if answer.get("timeout"):
            raise subprocess.TimeoutExpired(argv, timeout, stdout, stderr)
        return subprocess.CompletedProcess(argv, answer["code"], stdout, stderr)


_zygote = functools.cache(_Zygote)


#: Figure 8's waypoints and times as a study's ``[inputs]`` lines (with the header).
FIG8_WAYPOINTS = "[inputs]\nq0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\nt_s = 3.0\n"


def fig8_map(name: str, num_n: int, num_a: int, methods=("closed-form",),
             baselines=("williams",), samples: int = 51) -> str:
    """A study text: an n x a shape map around Figure 8 with the C1 rule at t_v."""
    method = ", ".join(f'"{m}"' for m in methods)
    flags = "\n".join(f"{b} = true" for b in baselines)
    return f"""\
name = "{name}"
description = "{num_n} x {num_a} shape map around Figure 8"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 3.0
n = {{ start = 2.0, stop = 80.0, num = {num_n}, log = true }}
a = {{ start = 0.0, stop = 2.4, num = {num_a} }}
n_v = 1.91
a_v = "c1"
[solver]
method = [{method}]
[sampling]
samples = {samples}
[baselines]
{flags}
"""


def run_and_report(tmp_path: Path, text: str, name: str):
    """Run the study ``text`` (``{name}`` filled in) through the CLI (2 workers, no recordings)
    and build its report: ``(results, report.md, index.html, report directory)``."""
    from pipeline.report import build_report
    from pipeline.rundir import read_results

    study = tmp_path / f"{name}.toml"
    study.write_text(text.format(name=name))
    r = run_cli("run", study, "--data", tmp_path / name, "--workers", "2", "--no-recordings")
    assert r.returncode == 0, r.stderr
    paths = build_report(tmp_path / name, tmp_path / "report")
    return (read_results(tmp_path / name), paths["markdown"].read_text(),
            paths["html"].read_text(), tmp_path / "report")


def example_run(out: Path) -> Path:
    """``studies/example.toml`` run through the CLI into ``out`` (2 workers, recordings)."""
    r = run_cli("run", EXAMPLE, "--data", out, "--workers", 2)
    assert r.returncode == 0, r.stderr
    return out


def series_sweep(tmp: Path) -> Path:
    """A 1-D sweep over n (:data:`SWEEP_CASES` cases, closed form, homotopy only, 201 samples)
    through the CLI: ``tmp/series-sweep.toml`` run into ``tmp/run`` (returned)."""
    (tmp / "series-sweep.toml").write_text(fig8_map("series-sweep", SWEEP_CASES, 1, baselines=(),
                                                    samples=201))
    r = run_cli("run", tmp / "series-sweep.toml", "--data", tmp / "run", "--workers", "2",
                env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return tmp / "run"


def panda_run(tmp: Path, study: str) -> Path:
    """A small Panda study (``study``'s text) run through the CLI into ``tmp/run`` (returned)."""
    (tmp / "dyn-panda.toml").write_text(study)
    r = run_cli("run", tmp / "dyn-panda.toml", "--data", tmp / "run")
    assert r.returncode == 0, r.stderr
    return tmp / "run"
