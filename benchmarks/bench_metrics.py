"""Metrics speed (issue 12), measured in one run against the reference path kept in the code.

- metrics cost per case: :func:`pipeline.core.metrics.step_metrics` (compiled, Newton) against
  :func:`pipeline.core.metrics.trajectory_metrics` on ``BatchSolution.profiles`` (numpy, golden
  section), and both against one 201-sample profile evaluation (``BatchSolution.profiles``);
- solve + metrics, cases per second in one process on 48,000 cases (chunks of 500, as a runner);
- single-joint designs per second (C1 + rest v, min peak jerk, Figure 8's times), the design
  search on the compiled metrics against the same search on the reference metrics.

``python benchmarks/bench_metrics.py`` or :func:`run` (``benchmarks/bench.py`` calls it).
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
from bench import _timeit as _best  # benchmarks/ is on the path: bench.py runs this part

from pipeline import solve_batch
from pipeline.core import kernels, shapes
from pipeline.core.metrics import step_metrics, trajectory_metrics
from pipeline.design import Goals, design, evaluation
from pipeline.run.cases import recording_times

FIG8 = dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0)


def _family(n_n: int, n_a: int) -> dict:
    """Figure 8's waypoints and times, C1 at t_v, end shapes on a grid (the sweep of bench.py)."""
    n, a = np.meshgrid(np.geomspace(2.0, 100.0, n_n), np.linspace(0.0, 2.4, n_a), indexing="ij")
    N = n.size
    out = {k: np.full(N, v) for k, v in FIG8.items()}
    out.update(n=n.ravel(), a=a.ravel(), n_v=np.full(N, 1.91),
               a_v=np.full(N, shapes.c1_a_v(FIG8["t_v"], 1.91)))
    return out


def _metrics(b, reference: bool = False):
    p = b.inputs
    args = (p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])
    if reference:
        return trajectory_metrics(b.profiles, *args)
    return step_metrics(b.terms(), *args)


def metrics_cost(n_cases: int = 2000) -> float:
    b = solve_batch(_family(40, n_cases // 40))
    N = b.S_v.size
    t = recording_times(b.inputs["t_v"], b.inputs["t_s"], 201)
    t0 = time.perf_counter()
    kernels.warm_up()
    load = time.perf_counter() - t0
    grid = _best(lambda: b.profiles(t)) / N
    new = _best(lambda: _metrics(b)) / N
    ref = _best(lambda: _metrics(b, reference=True), repeat=1) / N
    print(f"\nMetrics ({N} cases, Figure 8 family; kernel load {load:.2f} s):")
    print(f"  {'':44s}{'us/case':>10s}{'x profiles':>12s}")
    for name, x in (("one 201-sample profile evaluation (numpy)", grid),
                    ("metrics, reference (numpy, golden section)", ref),
                    ("metrics, compiled (Newton)", new)):
        print(f"  {name:44s}{x * 1e6:10.1f}{x / grid:12.2f}")
    print(f"  compiled / reference: {ref / new:.1f}x faster")
    return new / grid


def solve_and_metrics(n_cases: int = 48_000, chunk: int = 500) -> None:
    cases = _family(240, n_cases // 240)
    N = cases["n"].size

    def sweep():
        for lo in range(0, N, chunk):
            b = solve_batch({k: v[lo:lo + chunk] for k, v in cases.items()})
            _metrics(b)

    seconds = _best(sweep, repeat=1)
    print(f"\nSolve + metrics in one process, {N} cases in chunks of {chunk}: "
          f"{N / seconds:,.0f} cases/s ({seconds:.2f} s)")


@contextlib.contextmanager
def _reference_design_metrics():
    """The design search on the reference metrics: what ``evaluation._measure`` was before,
    after ``solve_batch`` (the compiled one-via pass, ``_compiled``, is not taken)."""
    fast = evaluation._measure

    def reference(bb, samples, refine, targets=None):  # every peak, as it was
        q = bb.inputs
        return trajectory_metrics(bb.profiles, q["t_v"], q["t_s"], q["q0"], q["via"], q["final"],
                                  samples=samples, refine=refine)

    evaluation._measure = reference
    try:
        with _solved_by_solve_batch():
            yield
    finally:
        evaluation._measure = fast


def designs(n_designs: int = 4) -> None:
    rng = np.random.default_rng(0)
    problems = [{**FIG8, "via": float(v)} for v in rng.uniform(60.0, 200.0, n_designs)]
    goals = Goals(continuity="C1", rest="v")
    design(problems[0], goals)  # the kernel loaded
    new = _best(lambda: [design(p, goals) for p in problems], repeat=1) / n_designs
    with _solved_by_solve_batch():
        batch = _best(lambda: [design(p, goals) for p in problems], repeat=1) / n_designs
    with _reference_design_metrics():
        ref = _best(lambda: [design(p, goals) for p in problems[:2]], repeat=1) / 2
    print(f"\nSingle-joint design (C1 + rest v, min peak jerk, Figure 8's times, {n_designs} via "
          f"points), designs/s:\n  compiled one-via pass + compiled metrics {1 / new:8.2f}\n"
          f"  solve_batch + compiled metrics          {1 / batch:8.2f} ({batch / new:.2f}x slower)\n"
          f"  solve_batch + reference metrics         {1 / ref:8.2f} ({ref / new:.1f}x slower)")


@contextlib.contextmanager
def _solved_by_solve_batch():
    """The design search with its candidates solved by ``solve_batch`` (the compiled one-via
    pass, ``evaluation._compiled``, not taken), the compiled metrics kept."""
    compiled = evaluation._compiled
    evaluation._compiled = lambda p, goals: False
    try:
        yield
    finally:
        evaluation._compiled = compiled


def run() -> dict:
    figures = {"metrics": metrics_cost()}
    solve_and_metrics()
    designs()
    return figures


if __name__ == "__main__":
    run()
