"""Benchmark of the certified 1-DOF toppra baseline (``toppra_path``): figures printed, nothing
asserted.

On the paths of the fig8-shape-map study (``studies/fig8-shape-map.toml``, a seeded sample of
its 1,200 cases, under the homotopy's own peak |v|, |a| as the runner gives them): the cost per
case of certified toppra in arc length (the default), certified toppra in s, and the fixed
1000-point call in s that every retiming made before certification, all measured in this run
(the machine is shared: compare the ratios), and the shares of ok / refined / inaccurate.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

from pipeline import solve_batch
from pipeline.baselines import baseline_cases, retime_path
from pipeline.core.domain import INPUTS
from pipeline.core.metrics import trajectory_metrics
from pipeline.study import load_study

STUDY = Path(__file__).resolve().parents[1] / "studies" / "fig8-shape-map.toml"

VARIANTS = (  # label, retime_path keywords
    ("fixed 1000 gridpoints, s", dict(gridpoints=1000, parameter="s")),
    ("certified, arc length (default)", dict()),
    ("certified, s", dict(parameter="s")),
)


def study_paths(n_cases: int | None = 200, seed: int = 0):
    """The study's paths and limits as the runner builds them: ``[(s, q, dq), ...], v, a``
    (a seeded sample of ``n_cases``, all with None)."""
    rows = load_study(STUDY).cases()
    if n_cases is not None and n_cases < len(rows):
        pick = np.sort(np.random.default_rng(seed).choice(len(rows), n_cases, replace=False))
        rows = rows.iloc[pick].reset_index(drop=True)
    b = solve_batch({k: rows[k].to_numpy(float) for k in INPUTS})
    p = b.inputs
    peaks = trajectory_metrics(b.profiles, p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])
    cases = [c for c in baseline_cases(rows, b, peaks, np.zeros(len(rows), bool)) if not c.skip]
    return [c.path for c in cases], [c.v_max for c in cases], [c.a_max for c in cases]


def _status(r) -> str:
    return r.status.split(" (")[0]


def run(n_cases: int | None = 200, seed: int = 0) -> dict:
    """Print the per-case cost of each variant and its ratio to the fixed call, and the status
    shares; return ``{label: (seconds a case, Counter of statuses, max |excess|)}``."""
    paths, v, a = study_paths(n_cases, seed)
    retime_path(*paths[0], v[0], a[0])  # import toppra outside the timed part
    out = {}
    for label, kw in VARIANTS:
        t0 = time.perf_counter()
        res = [retime_path(*path, v[i], a[i], **kw) for i, path in enumerate(paths)]
        dt = (time.perf_counter() - t0) / len(paths)
        out[label] = (dt, Counter(_status(r) for r in res),
                      float(np.nanmax(np.abs([r.excess for r in res]))))
    fixed = out[VARIANTS[0][0]][0]
    print(f"\ntoppra_path on {len(paths)} fig8-shape-map paths (own peaks), one run:")
    print(f"  {'':34s}{'ms/case':>9s}{'x fixed':>9s}{'max |excess|':>14s}  statuses")
    for label, (dt, counts, worst) in out.items():
        shares = ", ".join(f"{k} {100 * n / len(paths):.1f} %" for k, n in sorted(counts.items()))
        print(f"  {label:34s}{dt * 1e3:9.2f}{dt / fixed:9.3f}{worst:14.2e}  {shares}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="sample of the study (0: all 1,200)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    run(args.cases or None, args.seed)


if __name__ == "__main__":
    main()
