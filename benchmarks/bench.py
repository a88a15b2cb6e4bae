"""Benchmarks (``nox -s bench``): figures printed, nothing asserted.

1. Cost per case of each solver and baseline, measured in one run, as ratios to the closed form.
2. Throughput of a sweep (default 48,000 cases) on this machine: solve + metrics only with 1
   and 2 workers (the speed-up), and with recordings at 201 samples per profile on a tenth of
   them (bytes per case).
3. Automatic design (:mod:`pipeline.design`): designs per second for single-joint goal sets, the
   time to a Pareto front of 100 points, and a 7-joint Panda motion.
4. Worker deaths: a run with one injected case that kills every worker it runs on, against the
   same run without it, on the process and the dask backends (time ratios).
5. The parts in ``benchmarks/bench_*.py`` (each a module with ``run()``): metrics, toppra,
   recordings, fixed-time bounds.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline import solve_batch
from pipeline.baselines import jerk, optimum
from pipeline.baselines import toppra_path as retime
from pipeline.core.metrics import trajectory_metrics
from pipeline.core.paths import case_path
from pipeline.run.runner import run_study
from pipeline.study import parse_study

KEYS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")


def _cases(n_cases: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    t_s = np.full(n_cases, 3.0)
    return dict(q0=np.full(n_cases, 30.0), via=np.full(n_cases, 180.0), final=np.full(n_cases, 120.0),
                t_v=np.full(n_cases, 1.5), t_s=t_s, n=np.exp(rng.uniform(np.log(2), np.log(100), n_cases)),
                a=rng.uniform(0.0, 2.4, n_cases), n_v=np.full(n_cases, 1.91),
                a_v=np.full(n_cases, 0.8734))


def _timeit(fn, repeat=3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def per_case_costs(n_batch: int = 2000, n_slow: int = 20) -> None:
    c = _cases(n_batch)
    closed = _timeit(lambda: solve_batch(c)) / n_batch
    fixed = _timeit(lambda: solve_batch(c, method="fixed-point")) / n_batch
    b = solve_batch(c)
    p = b.inputs
    metrics = _timeit(lambda: trajectory_metrics(b.profiles, p["t_v"], p["t_s"], p["q0"], p["via"],
                                                 p["final"]), repeat=1) / n_batch
    b.metrics()  # compile or load the kernel outside the timing
    compiled = _timeit(lambda: b.metrics(), repeat=1) / n_batch
    m = b.metrics()
    samples = [case_path(b, i) for i in range(n_slow)]

    statuses = []

    def toppra():  # certified against the exact optimum (the baseline's default)
        statuses[:] = [retime.retime_path(*samples[i], m["v_peak"][i], m["a_peak"][i]).status
                       for i in range(n_slow)]

    def toppra_fixed():  # one uniform pass of 1000 gridpoints (before certification)
        for i in range(n_slow):
            retime.retime_path(*samples[i], m["v_peak"][i], m["a_peak"][i], gridpoints=1000,
                              parameter="s")

    def exact():
        for i in range(n_slow):
            s, q, dq = samples[i]
            optimum.path_optimal_duration(q, m["v_peak"][i], m["a_peak"][i], dq_ds=dq, s=s)

    def ruck():
        for i in range(n_slow):
            jerk.ruckig_free_via(30.0, 180.0, 120.0, m["v_peak"][i], m["a_peak"][i], m["j_peak"][i])

    retime.retime_path(*samples[0], m["v_peak"][0], m["a_peak"][0])  # imports, first calls
    t_toppra = _timeit(toppra, repeat=1) / n_slow
    t_fixed = _timeit(toppra_fixed, repeat=1) / n_slow
    t_exact = _timeit(exact, repeat=1) / n_slow
    t_ruckig = _timeit(ruck, repeat=1) / n_slow
    print(f"\nPer-case cost (Figure 8 shape family, {n_batch} cases vectorized, {n_slow} for per-case "
          "baselines):")
    print(f"{'':34s}{'us/case':>12s}{'x closed form':>16s}")
    for name, t in [("closed form (solve_batch)", closed), ("fixed-point iteration (9)", fixed),
                    ("metrics, numpy reference", metrics), ("metrics, compiled kernel", compiled),
                    ("exact 1-DOF optimum", t_exact),
                    ("toppra, 1000 uniform gridpoints", t_fixed),
                    ("toppra certified (same path)", t_toppra), ("ruckig (via state free)", t_ruckig)]:
        print(f"{name:34s}{t * 1e6:12.1f}{t / closed:16.1f}")
    refined = sum(s != "ok" for s in statuses)
    print(f"toppra certified / 1000 uniform: {t_toppra / t_fixed:.2f}x; {refined} of {n_slow} "
          f"refined or flagged ({', '.join(sorted(set(statuses)))})")


STUDY = """
name = "bench"
[inputs]
q0 = 30.0
via = 180.0
final = 120.0
t_v = 1.5
t_s = 3.0
n = {{ start = 2.0, stop = 100.0, num = {num_n}, log = true }}
a = {{ start = 0.0, stop = 2.4, num = 200 }}
n_v = 1.91
a_v = "c1"
[sampling]
samples = 201
"""


def sweep(n_cases: int) -> dict:
    """The sweep through :func:`pipeline.run.runner.run_study`: tables only with 1 and 2 workers on
    ``n_cases``, and with recordings (2 workers) on a tenth of them."""
    import tomllib

    def study_of(n):
        return parse_study(tomllib.loads(STUDY.format(num_n=max(1, n // 200))), "bench.toml")

    study, small = study_of(n_cases), study_of(max(200, n_cases // 10))
    print(f"\nSweep (closed form, metrics, no baselines; {study.size} cases, {small.size} with "
          "recordings):")
    tmp = Path(tempfile.mkdtemp(prefix="bench-"))
    figures = {}
    try:
        rates = {}
        for label, s, workers, rec in [("1 worker, tables only", study, 1, False),
                                       ("2 workers, tables only", study, 2, False),
                                       ("2 workers, with recordings (201 samples)", small, 2, True)]:
            out = tmp / label.replace(" ", "_").replace(",", "")
            t0 = time.perf_counter()
            run_study(s, out, workers=workers, recordings=rec, progress_stream=open("/dev/null", "w"))
            dt = time.perf_counter() - t0
            rates[label] = s.size / dt
            size = sum(f.stat().st_size for f in (out / "recordings").glob("*.rrd")) if rec else 0
            extra = f", {size / s.size / 1024:.1f} KiB of recording per case" if rec else ""
            if rec:
                figures["recording KiB"] = size / s.size / 1024
            print(f"  {label:44s}{s.size:8d} cases {dt:7.1f} s {rates[label]:9.0f} cases/s{extra}")
            shutil.rmtree(out)
        print(f"  speed-up of 2 workers over 1: "
              f"{rates['2 workers, tables only'] / rates['1 worker, tables only']:.2f}x")
        figures["sweep"] = rates["2 workers, tables only"]
        figures["sweep, recordings"] = rates["2 workers, with recordings (201 samples)"]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return figures


#: The speed targets: (what, unit, must reach, goal, higher is better).
TARGETS = {
    "sweep": ("sweep, solve + metrics, no recordings, 2 workers", "cases/s", 20_000, 50_000, True),
    "sweep, recordings": ("sweep with recordings, 2 workers", "cases/s", 5_000, 10_000, True),
    "recording KiB": ("recording size per case (201 samples)", "KiB", 10.0, 6.5, False),
    "design": ("single-joint design (C1 + rest v)", "designs/s", 5.0, 10.0, True),
    "panda": ("7-joint Panda motion (C1, rest v, min t_s)", "s", 10.0, 5.0, False),
    "metrics": ("metrics cost / one 201-sample profile evaluation", "x", 2.0, 1.2, False),
    "fixed-time bound": ("fixed-time bound per case, worst mean over k = 1..4", "ms", 2.0, 1.0,
                         False),
}


def summary(figures: dict) -> None:
    """The figures of this run next to their targets."""
    rows = [(k, figures[k]) for k in TARGETS if k in figures]
    if not rows:
        return
    print(f"\nSpeed figures of this run against the targets:\n  {'figure':52s}{'measured':>12s}"
          f"{'must':>9s}{'goal':>9s}  unit")
    for k, x in rows:
        what, unit, must, goal, higher = TARGETS[k]
        met = (x >= must) if higher else (x <= must)
        print(f"  {what:52s}{x:12,.2f}{must:9,g}{goal:9,g}  {unit}{'' if met else '  (below must)'}")


def designs(n_designs: int = 6) -> dict:
    """Designs per second for single-joint goal sets; time to a 100-point front; a motion."""
    from pipeline.core import kernels
    from pipeline.design import Goals, design, design_motion, pareto_front
    from pipeline.robot.robots import load_robot

    kernels.warm_up()  # the compiled metrics, loaded once (as the runner does before forking)
    figures = {}
    fig8 = {"q0": 30.0, "via": 180.0, "final": 120.0, "t_v": 1.5, "t_s": 3.0}
    rng = np.random.default_rng(1)
    problems = [{**fig8, "via": float(v)} for v in rng.uniform(60.0, 200.0, n_designs)]
    t0 = time.perf_counter()
    design(fig8, Goals(continuity="C1", rest="v"))  # first call: scipy's optimizers imported
    print(f"\nAutomatic design (Figure 8's times, random via points; default search settings; "
          f"the first design of a process {time.perf_counter() - t0:.2f} s):")
    print(f"  {'goal set':52s}{'free':>5s}{'designs/s':>11s}{'evals/design':>14s}")
    for goals in (Goals(continuity="C2", rest="va"), Goals(continuity="C1", rest="v"),
                  Goals(continuity="C1"), Goals(continuity="C0", no_overshoot=True),
                  Goals(continuity="C1", rest="v", v_max=400.0, a_max=2000.0,
                        minimize="t_s")):
        t0 = time.perf_counter()
        out = [design(p, goals) for p in problems]
        dt = time.perf_counter() - t0
        free = {"C0": 2, "C1": 1, "C2": 0}[goals.continuity] + {"none": 2, "v": 1, "va": 0}[
            goals.rest] + (goals.minimize == "t_s")
        what = (f"{goals.continuity}, rest {goals.rest}"
                + (", no overshoot" if goals.no_overshoot else "")
                + (", |v|, |a| limits" if goals.limited else "") + f"; min {goals.minimize}")
        evals = np.mean([d.evaluations for d in out])
        print(f"  {what:52s}{free:5d}{len(out) / dt:11.2f}{evals:14.0f}")
        if (goals.continuity, goals.rest, goals.minimize) == ("C1", "v", "j_peak"):
            figures["design"] = len(out) / dt
    goals = Goals(continuity="C1", pareto=("overshoot", "j_peak"))
    t0 = time.perf_counter()
    d = pareto_front(fig8, goals, size=100, generations=100)
    dt = time.perf_counter() - t0
    print(f"  Pareto front overshoot vs j_peak (C1, Figure 8), NSGA-II 100 x 100: {dt:.1f} s, "
          f"{len(d.front)} non-dominated points, {d.evaluations} evaluations")
    robot = load_robot("panda")
    wp = {"q0": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
          "via": [0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2],
          "final": [1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5]}
    t0 = time.perf_counter()
    m = design_motion(wp, 1.5, 3.0, robot, continuity="C1", rest="v", minimize="t_s")
    dt = time.perf_counter() - t0
    print(f"  Panda motion (7 joints, C1, rest v, min t_s): {dt:.1f} s, t_s = {m.t_s:.4f} s, "
          f"toppra T* = {m.toppra.duration:.4f} s (t_s / T* = {m.t_s / m.toppra.duration:.3f})")
    figures["panda"] = dt
    return figures


def worker_deaths(n_cases: int = 2000) -> None:
    """One killer case (:data:`pipeline.run.cases.FAULT_ENV`) against a clean run, per backend."""
    import os
    import tomllib

    from pipeline.run.cases import FAULT_ENV

    study = parse_study(tomllib.loads(STUDY.format(num_n=max(1, n_cases // 200))), "bench.toml")
    victim = str(study.cases()["case_id"].iloc[study.size // 3])
    print(f"\nWorker deaths ({study.size} cases, 2 workers, with recordings; one case kills "
          "every worker it runs on):")
    tmp = Path(tempfile.mkdtemp(prefix="bench-"))
    null = open(os.devnull, "w")
    try:
        for backend in ("process", "dask"):
            seconds = {}
            for label, fault in (("clean", None), ("killer", victim)):
                if fault:
                    os.environ[FAULT_ENV] = fault
                t0 = time.perf_counter()
                try:
                    run_study(study, tmp / f"{backend}-{label}", workers=2, backend=backend,
                              progress_stream=null)
                finally:
                    os.environ.pop(FAULT_ENV, None)
                seconds[label] = time.perf_counter() - t0
            print(f"  {backend:8s} clean {seconds['clean']:6.1f} s, with the killer case "
                  f"{seconds['killer']:6.1f} s: {seconds['killer'] / seconds['clean']:.2f}x")
    finally:
        null.close()
        shutil.rmtree(tmp, ignore_errors=True)


PARTS = ("bench_metrics", "bench_toppra", "bench_recording", "bench_fixed_time")


def _part(name: str) -> dict:
    """Run ``benchmarks/<name>.py``'s ``run()``; its figures (a dict, or none)."""
    import importlib
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    try:
        return importlib.import_module(name).run() or {}
    finally:
        sys.path.pop(0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=48_000,
                    help="sweep size (default 48000; a tenth of it with recordings)")
    ap.add_argument("--only", choices=("costs", "sweep", "design", "deaths", *PARTS),
                    help="run one part")
    args = ap.parse_args()
    figures: dict = {}
    if args.only in (None, "costs"):
        per_case_costs()
    if args.only in (None, "sweep"):
        figures.update(sweep(args.cases))
    if args.only in (None, "design"):
        figures.update(designs())
    if args.only in (None, "deaths"):
        worker_deaths()
    for name in PARTS:
        if args.only in (None, name) and (Path(__file__).parent / f"{name}.py").exists():
            figures.update(_part(name))
    summary(figures)


if __name__ == "__main__":
    main()
