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

from pipeline.robots import available_robots, load_robot

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
ROBOT_FILES = {f"pipeline/robot_files/{name}.toml": (REPO / "pipeline" / "robot_files" / f"{name}.toml")
               .read_bytes() for name in available_robots()}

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
    assert ROBOT_FILES and "pipeline/robot_files/panda.toml" in ROBOT_FILES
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


def test_a_robot_study_runs_from_the_installed_wheel(wheel, tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)],
         cwd=tmp_path)
    python = str(venv / "bin" / "python")
    # The dependencies come from the running interpreter (the system's, or a nox/CI venv's,
    # which --system-site-packages alone would not see); pip comes from there too.
    purelib = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                        cwd=tmp_path).strip())
    (purelib / "_parent_env.pth").write_text(
        "".join(f"{p}\n" for p in dict.fromkeys([sysconfig.get_path("purelib"),
                                                  sysconfig.get_path("platlib")])))
    _run([python, "-m", "pip", "install", "--no-deps", "--force-reinstall", "--no-index", "-q",
          str(wheel)], cwd=tmp_path)
    # from outside the repository: the venv's pipeline is the wheel's, not the editable checkout
    where = json.loads(_run([python, "-c", "import json, pipeline, pipeline.robots as r; print("
                             "json.dumps([pipeline.__file__, str(r.ROBOTS_DIR), r.available_robots()]))"],
                            cwd=tmp_path))
    assert Path(where[0]).resolve().is_relative_to(venv.resolve()), where
    assert Path(where[1]).resolve() == (purelib / "pipeline" / "robot_files").resolve(), where
    assert where[2] == available_robots()

    study = tmp_path / "wheel-panda.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    _run([python, "-m", "pipeline", "run", str(study), "--out", str(out), "--no-recordings",
          "--workers", "1"], cwd=tmp_path)
    rows = pd.read_parquet(out / "results.parquet")
    panda = load_robot("panda")
    assert len(rows) == panda.dof
    assert sorted(rows["joint_name"]) == sorted(panda.joint_names)
    assert set(rows["status"]) <= {"exact", "converged"}, rows["status"].tolist()
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"
