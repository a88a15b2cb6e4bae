"""The package's layout holds: no import cycles, the layers of ARCHITECTURE.md (core, robot, run),
one error family, one definition of the model's inputs and the run-directory names."""

from __future__ import annotations

import ast
import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import pipeline
import pipeline.errors

ROOT = Path(pipeline.__file__).resolve().parent
#: The one error family: a leaf every layer may import.
ERRORS = "pipeline.errors"


def _in(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Package modules imported anywhere in a module (functions included), resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name and t.startswith("pipeline"):
                out.add(t)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    graph = {}
    for name, path in mods.items():
        deps = _imports(name, path, known)
        # a package's __init__ only re-exports: importing a submodule imports its package first
        graph[name] = {d for d in deps if not name.startswith(d + ".")}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            if d.rpartition(".")[0] == n or _is_init_of(d, n):
                continue
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def _is_init_of(package: str, module: str) -> bool:
    return module.startswith(package + ".")


def test_no_import_cycles_between_modules():
    graph = _graph()
    # a package's __init__ re-exporting its own submodules is not a cycle
    pruned = {n: {d for d in deps if not d.startswith(n + ".")} for n, deps in graph.items()}
    cycle = _cycle(pruned)
    assert cycle is None, " -> ".join(cycle)


#: The layers (ARCHITECTURE.md): each package and what it may import besides itself and the
#: error family; None where anything below the CLI may import it.
LAYERS = {
    "pipeline.core": (),  # the model, the solvers, the metrics and their kernels
    "pipeline.robot": ("pipeline.core",),  # robot files, dynamics, the tracking simulation
}
#: pipeline/run/ (cases, runner, executors, progress) is imported only by these.
RUN_IMPORTERS = ("pipeline.run", "pipeline.cli", "pipeline.report")


def _violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that breaks a layer rule, as ``"importer imports imported"``."""
    out = []
    for name, deps in sorted(graph.items()):
        for layer, below in LAYERS.items():
            if _in(name, layer):
                ok = (layer, *below)
                out += [f"{name} imports {d}" for d in sorted(deps)
                        if d not in (ERRORS, "pipeline") and not any(_in(d, p) for p in ok)]
        if not any(_in(name, p) for p in RUN_IMPORTERS):
            out += [f"{name} imports {d}" for d in sorted(deps) if _in(d, "pipeline.run")]
    return out


def test_the_layers_hold():
    """core imports nothing above it; robot imports only core; run/ is imported only by the CLI
    and the report."""
    graph = _graph()
    for layer, members in (("pipeline.core", ("model", "solvers", "kernels")),
                           ("pipeline.robot", ("robots", "dynamics", "simulation")),
                           ("pipeline.run", ("cases", "runner", "executors", "progress"))):
        assert {f"{layer}.{m}" for m in members} <= set(graph), layer
    assert _violations(graph) == []


@pytest.mark.parametrize("importer, imported", [
    ("pipeline.core.model", "pipeline.baselines.williams"),  # the core reaching up
    ("pipeline.robot.dynamics", "pipeline.design.motion"),  # the robot beyond the core
    ("pipeline.recording.write", "pipeline.run.cases"),  # run/ from below the report
])
def test_a_broken_layer_rule_is_reported(importer, imported):
    graph = _graph()
    graph[importer] = graph[importer] | {imported}
    assert _violations(graph) == [f"{importer} imports {imported}"]


def test_every_public_error_class_derives_from_pipeline_error():
    seen = []
    for name in _modules():
        if name.endswith("__main__"):
            continue
        mod = __import__(name, fromlist=["_"])
        for obj in vars(mod).values():
            if inspect.isclass(obj) and issubclass(obj, Exception) and \
                    obj.__module__.startswith("pipeline") and not obj.__name__.startswith("_"):
                seen.append(obj)
                assert issubclass(obj, pipeline.errors.PipelineError), obj
    assert len(set(seen)) >= 7


def test_every_public_error_class_is_defined_in_errors_py():
    for name, path in _modules().items():
        if name == "pipeline.errors":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            # private control-flow exceptions (never shown to a user) may live where they are used
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_") and any(
                    getattr(b, "id", "").endswith(("Error", "Exception")) for b in node.bases):
                pytest.fail(f"{name}: class {node.name} (errors live in pipeline/errors.py)")


@pytest.mark.parametrize("literal", [
    r'\(\s*"q0",\s*"via",\s*"final",\s*"t_v",\s*"t_s",\s*"n",\s*"a",\s*"n_v",\s*"a_v"\s*\)',
    r'"results\.parquet"', r'"manifest\.json"',
])
def test_names_are_defined_once(literal):
    where = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*.py")
             if re.search(literal, p.read_text(encoding="utf-8"))]
    assert len(where) == 1, where


def test_the_code_cites_docs_model_md_which_exists():
    text = "\n".join(p.read_text(encoding="utf-8") for p in ROOT.rglob("*.py"))
    assert "docs/model.md" in text
    assert not re.search(r"(?<!docs/)MODEL\.md", text)
    doc = (ROOT.parent / "docs" / "model.md").read_text(encoding="utf-8")
    for heading in re.findall(r'docs/model\.md``?, "([^"]+)"', text):
        assert heading in doc, heading


def test_help_does_not_import_the_heavy_outer_layers():
    code = ("import sys, runpy; sys.argv = ['pipeline', '--help']\n"
            "try:\n    runpy.run_module('pipeline', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "heavy = ('matplotlib', 'rerun', 'toppra', 'dask', 'pymoo', 'numba')\n"
            "print('loaded:' + ','.join(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "loaded:", out.stdout


def test_the_files_the_scheduler_runs_first_exist():
    """tests/conftest.py's FIRST names test files by path: a renamed one would silently drop
    out of the order."""
    from tests.conftest import FIRST

    assert len(set(FIRST)) == len(FIRST)
    assert [f for f in FIRST if not (ROOT.parent / f).is_file()] == []
