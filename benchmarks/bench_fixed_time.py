"""Fixed-time bounds (issue 25), measured in one run against the reference path.

Random cases (k = 1..4 via points, segments 0.2 to 1 s, positions in [-100, 100], random end
conditions): the cost per case of each bound (:func:`pipeline.baselines.least_peak.least_peak`,
fallbacks included) and of the minimum-jerk spline (vectorized), the fraction the fast path
certifies and the largest gap; as ratios to the reference: HiGHS on a uniform grid of 2,000
piecewise-constant cells per case (:func:`pipeline.baselines.least_peak.grid_lp`).

``python benchmarks/bench_fixed_time.py`` or :func:`run` (``benchmarks/bench.py`` calls it).
"""

from __future__ import annotations

import time

import numpy as np

from pipeline.baselines import least_peak as lp
from pipeline.baselines.min_jerk import min_jerk_spline


def _cases(n: int, k: int, seed: int):
    rng = np.random.default_rng(seed)
    t = np.concatenate([np.zeros((n, 1)), np.cumsum(rng.uniform(0.2, 1.0, (n, k + 1)), 1)], 1)
    return t, rng.uniform(-100, 100, (n, k + 2)), rng.choice(lp.ENDS, n)


def _reference(t, p, order, end, cells=2000) -> float:
    """Seconds of the reference: the LP on a uniform grid (scaled as least_peak scales)."""
    T = t[-1]
    c, d, b = lp.constraint_rows(t / T, p, order, end)
    prob = lp._Problem.make(t / T, c, d, b / max(np.max(np.abs(b)), 1e-300))
    start = time.perf_counter()
    lp.grid_lp(prob, np.linspace(0.0, 1.0, cells + 1))
    return time.perf_counter() - start


def run(n: int = 100, n_ref: int = 5) -> dict:
    lp.least_peak([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 2, "v")  # imports (scipy) outside the timing
    lp.grid_lp(lp._Problem.make(np.array([0.0, 1.0]), np.array([1.0]), np.array([1]),
                                np.array([1.0])), np.linspace(0, 1, 5))
    print(f"\nFixed-time bounds ({n} random cases per k and bound; reference: HiGHS on 2,000 "
          f"uniform cells, {n_ref} cases)")
    print(f"  {'bound':22s}{'k':>3s}{'fast path':>11s}{'mean ms':>9s}{'max ms':>9s}"
          f"{'max gap':>10s}{'ref ms':>9s}{'x ref':>8s}")
    means = []
    for order, name in ((1, "least |v|"), (2, "least |a|"), (3, "least |j|")):
        for k in (1, 2, 3, 4):
            t, p, ends = _cases(n, k, seed=10 * order + k)
            out = [lp.least_peak(t[i], p[i], order, ends[i]) for i in range(n)]
            cost = np.array([r.solve_time for r in out])
            fast = np.mean([r.status == "ok" for r in out])
            trusted = [r.gap for r in out if r.ok]
            ref = np.mean([_reference(t[i], p[i], max(order, 2), ends[i]) for i in range(n_ref)])
            means.append(cost.mean())
            print(f"  {name:22s}{k:3d}{100 * fast:10.0f}%{1e3 * cost.mean():9.2f}"
                  f"{1e3 * cost.max():9.2f}{max(trusted):10.1e}{1e3 * ref:9.2f}"
                  f"{cost.mean() / ref:8.3f}")
    for k in (1, 2, 3, 4):
        t, p, _ = _cases(10 * n, k, seed=k)
        start = time.perf_counter()
        min_jerk_spline(t, p).jerk_cost()
        per = (time.perf_counter() - start) / (10 * n)
        print(f"  {'minimum-jerk spline':22s}{k:3d}{'':>11s}{1e3 * per:9.4f}  (vectorized, "
              f"{10 * n} cases)")
    # the target's figure: each LP bound's mean over random cases of every k = 1..4 (orders 2,
    # 3; order 1 is closed form), the worse of the two
    per_bound = {name: float(np.mean(means[4 * i:4 * i + 4]))
                 for i, name in ((1, "least |a|"), (2, "least |j|"))}
    for name, mean in per_bound.items():
        print(f"  {name}: {1e3 * mean:.2f} ms per case on average over k = 1..4")
    return {"fixed-time bound": 1e3 * max(per_bound.values())}


if __name__ == "__main__":
    run()
