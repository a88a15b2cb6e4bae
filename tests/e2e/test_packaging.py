"""The built wheel and sdist carry the robot files, and a robot study runs from the installed wheel
(issue 10, finding 16: ``robot = "panda"`` used to work only from a checkout).

Real builds (setuptools through pip, no build isolation: nothing is downloaded), a real venv that
sees the running interpreter's packages but imports ``pipeline`` from the wheel, a real run.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from pipeline.robot.robots import available_robots, load_robot

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
ROBOT_FILES = {f"pipeline/robot/robot_files/{name}.toml":
               (REPO / "pipeline" / "robot" / "robot_files" / f"{name}.toml").read_bytes()
               for name in available_robots()}

# Like studies/panda-via.toml, as small as a design can be.
STUDY = """name = "wheel-panda"
description = "packaging test: a Panda through a via pose, run from the installed wheel"
robot = "panda"

[inputs]
t_v = 1.5
t_s = 3.0

[joints]
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
via = [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2]
final = [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]

[design]
continuity = "C1"
rest = "v"
minimize = "j_peak"
population = 8
generations = 3
"""


def _run(args, cwd, timeout=300, env=None):
    r = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                       env={**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
                            "CI": "1", **(env or {})})
    assert r.returncode == 0, f"{args} -> {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """What setuptools builds from (pyproject.toml, its readme, the package), copied out of the
    checkout so that the build writes nothing into the work tree."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    shutil.copytree(REPO / "pipeline", src / "pipeline",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return src


@pytest.fixture(scope="module")
def wheel(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation",
          "--no-index", "-q", "-w", str(out)], cwd=source)
    (path,) = out.glob("iostv_hf_pipeline-*.whl")
    return path


def test_wheel_and_sdist_hold_the_robot_files(wheel, source, tmp_path):
    assert ROBOT_FILES and "pipeline/robot/robot_files/panda.toml" in ROBOT_FILES
    with zipfile.ZipFile(wheel) as z:
        for name, content in ROBOT_FILES.items():
            assert z.read(name) == content, name
    # the sdist, through the backend's PEP 517 hook (what `python -m build --sdist` calls)
    _run([sys.executable, "-c", "import sys; from setuptools import build_meta; "
          "build_meta.build_sdist(sys.argv[1])", str(tmp_path)], cwd=source)
    (sdist,) = tmp_path.glob("iostv_hf_pipeline-*.tar.gz")
    with tarfile.open(sdist) as t:
        (top,) = {m.name.split("/")[0] for m in t.getmembers()}
        for name, content in ROBOT_FILES.items():
            assert t.extractfile(f"{top}/{name}").read() == content, name


def _inherit_parent_env(python, cwd) -> Path:
    """A new venv sees the running interpreter's packages (the system's, or a nox/CI venv's,
    which --system-site-packages alone would not see) through a .pth in its purelib (returned).
    They are added as site directories (site.addsitedir), so their own .pth files are read too:
    pin's cmeel prefix (Pinocchio, which a robot file with a URDF needs at load) is one."""
    purelib = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                        cwd=cwd).strip())
    (purelib / "_parent_env.pth").write_text(
        "".join(f"import site; site.addsitedir({p!r})\n"
                for p in dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])))
    return purelib


def test_a_robot_study_runs_from_the_installed_wheel(wheel, tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)],
         cwd=tmp_path)
    python = str(venv / "bin" / "python")
    # The dependencies, pip among them, come from the running interpreter
    purelib = _inherit_parent_env(python, tmp_path)
    _run([python, "-m", "pip", "install", "--no-deps", "--force-reinstall", "--no-index", "-q",
          str(wheel)], cwd=tmp_path)
    # from outside the repository: the venv's pipeline is the wheel's, not the editable checkout
    where = json.loads(_run([python, "-c", "import json, pipeline, pipeline.robot.robots as r; print("
                             "json.dumps([pipeline.__file__, str(r.ROBOTS_DIR), r.available_robots()]))"],
                            cwd=tmp_path))
    assert Path(where[0]).resolve().is_relative_to(venv.resolve()), where
    assert Path(where[1]).resolve() == (purelib / "pipeline" / "robot" / "robot_files").resolve(), where
    assert where[2] == available_robots()

    study = tmp_path / "wheel-panda.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    _run([python, "-m", "pipeline", "run", str(study), "--data", str(out), "--no-recordings",
          "--workers", "1"], cwd=tmp_path)
    rows = pd.read_parquet(out / "results.parquet")
    panda = load_robot("panda")
    assert len(rows) == panda.dof
    assert sorted(rows["joint_name"]) == sorted(panda.joint_names)
    assert set(rows["status"]) <= {"exact", "converged"}, rows["status"].tolist()
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"


def _own_shell_block() -> list[str]:
    """The commands of the README's "The CLI in your own shell" block, comments dropped."""
    text = (REPO / "README.md").read_text()
    block = text.split("**The CLI in your own shell.**", 1)[1].split("```sh\n", 1)[1]
    block = block.split("```", 1)[0]
    return [line.split("  #")[0].strip() for line in block.splitlines() if line.strip()]


def test_the_readmes_own_shell_commands_install_the_cli_from_a_clone(tmp_path):
    """Issue 23, item 6: after the quick start, the README's lines give a shell of one's own a
    working ``python -m pipeline``.  Run as written in a copy of the clone; the one stand-in:
    the dependencies come from the running interpreter (a .pth, as above) instead of the index,
    and its setuptools builds (what pip would fetch into an isolated build) in place of the
    older one a new venv bundles."""
    lines = _own_shell_block()
    assert lines[0] == "python -m venv .venv" and lines[2] == "pip install -e ."
    clone = tmp_path / "clone"
    clone.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, clone / name)
    for name in ("pipeline", "studies"):
        shutil.copytree(REPO / name, clone / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    env = {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "PIP_NO_INDEX": "1", "PIP_NO_BUILD_ISOLATION": "0", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    _run(["bash", "-c", f"set -e; {lines[0]}"], cwd=clone, env=env)
    python = clone / ".venv" / "bin" / "python"
    purelib = _inherit_parent_env(python, clone)
    for old in purelib.glob("setuptools*"):
        shutil.rmtree(old) if old.is_dir() else old.unlink()
    out = _run(["bash", "-c", "set -e; " + "; ".join(lines[1:])
                + "; python -c 'import pipeline; print(pipeline.__file__)'"], cwd=clone, env=env)
    assert "study example" in out and "cases = " in out, out
    assert Path(out.strip().splitlines()[-1]).resolve() == (clone / "pipeline" / "__init__.py").resolve()


_BLOCKER = """\
import importlib.abc, runpy, sys
hidden = sys.argv[1]
class Missing(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] == hidden:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Missing())
sys.argv = ["pipeline", *sys.argv[2:]]
runpy.run_module("pipeline", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("module, pip, command", [
    ("pandas", "pandas", ["run", "studies/example.toml", "--dry-run"]),
    ("rerun", "rerun-sdk", ["view", "paper", "--print"]),
    ("numpy", "numpy", ["paper"]),
])
def test_a_missing_dependency_ends_in_one_line_naming_what_to_install(module, pip, command):
    """The dependency hidden from the import system (a finder that raises what Python raises
    for an absent module), ``python -m pipeline`` run as usual: one line, exit 2."""
    r = subprocess.run([sys.executable, "-c", _BLOCKER, module, *command], cwd=REPO,
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO), "CI": "1"})
    assert r.returncode == 2, r.stderr
    assert r.stderr == (f"error: missing dependency {module!r} (pip package {pip}) in this Python "
                        "(python -m pipeline needs the package's dependencies): from the clone, "
                        "pip install -e .  (or use nox's environment: . .nox/paper/bin/activate)\n")
