"""How far the compiled closed form (``kernels.solved_one_via``) lies from numpy's
``solve_batch`` on this CPU (issue 23; README "Reproducibility"): the largest differences of
``L``, ``C``, ``S_v`` and ``c`` in eps of their first-order condition (tests/core/test_kernels.py,
``COND_EPS``) and in raw ulps, over ``N`` random domain cases.

The cases are drawn as tests/support/strategies.py's ``domain_cases`` and ``via_cases`` draw them (half
each, the same distributions, vectorized: hypothesis draws ~60 cases a second).  Run it under
each setting of ``nox -s cpu_targets``::

    PYTHONPATH=. python benchmarks/cpu_ulps.py [N]
    NUMBA_CPU_NAME=generic NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL" PYTHONPATH=. python ...
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from pipeline.core import kernels
from pipeline.core.domain import INPUTS, MOVE_MIN, POLE_MARGIN, Q_MAX, T_MAX, T_MIN, in_domain, pole_bound
from pipeline.core.solvers import solve_batch
from tests.core.test_kernels import closed_form_differences


def _log_uniform(rng, lo, hi, n):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


def _resolvable(q0, via, final):
    """strategies.resolvable: moves below MOVE_MIN x the largest waypoint made 0."""
    top = np.maximum.reduce([np.abs(q0), np.abs(via), np.abs(final)])
    small = lambda d: (np.abs(d) > 0) & (np.abs(d) < MOVE_MIN * top)  # noqa: E731
    via = np.where(small(via - q0), q0, via)
    return q0, via, np.where(small(final - via), via, final)


def domain_cases(rng, n: int) -> dict:
    """strategies.domain_cases, ``n`` at once."""
    ts = _log_uniform(rng, T_MIN, T_MAX, n)
    x = _log_uniform(rng, 1e-12, 0.5, n)
    tv = np.maximum(T_MIN, ts * np.where(rng.random(n) < 0.5, x, 1.0 - x))
    tv = np.where(tv < ts, tv, ts / 2)
    top = _log_uniform(rng, 1e-300, Q_MAX, n)

    def position():
        scale = np.where(rng.random(n) < 0.5, 1.0, _log_uniform(rng, MOVE_MIN, 1.0, n))
        return rng.choice([-1.0, 1.0], n) * top * scale

    q0 = position()
    via = np.where(rng.integers(0, 10, n) == 0, q0, position())
    final = np.where(rng.integers(0, 10, n) == 0, via, position())

    def shape(T):
        gap = np.where(rng.random(n) < 0.5, _log_uniform(rng, 1.01 * POLE_MARGIN, 1.0, n),
                       _log_uniform(rng, 1.0, 1e6, n))
        return pole_bound(T) - gap * np.maximum(1.0, T)

    q0, via, final = _resolvable(q0, via, final)
    return dict(q0=q0, via=via, final=final, t_v=tv, t_s=ts, n=1.0 + _log_uniform(rng, 1e-12, 1e300, n),
                a=shape(ts), n_v=1.0 + _log_uniform(rng, 1e-12, 1e300, n), a_v=shape(tv))


def via_cases(rng, n: int) -> dict:
    """strategies.via_cases, ``n`` at once."""
    ts = rng.uniform(0.2, 20.0, n)
    tv = ts * rng.uniform(0.05, 0.95, n)
    q0, via, final = _resolvable(*(rng.uniform(-360.0, 360.0, n) for _ in range(3)))
    return dict(q0=q0, via=via, final=final, t_v=tv, t_s=ts,
                n=_log_uniform(rng, 1.05, 300.0, n), a=pole_bound(ts) - rng.uniform(0.05, 8.0, n),
                n_v=_log_uniform(rng, 1.05, 300.0, n), a_v=pole_bound(tv) - rng.uniform(0.05, 8.0, n))


def _ulps(got, want):
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    with np.errstate(invalid="ignore"):
        d = np.abs(got - want) / np.spacing(np.fmax(np.abs(got), np.abs(want)))
    return np.where(same, 0.0, d)


def run(N: int = 200_000, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    a, b = domain_cases(rng, N // 2), via_cases(rng, N - N // 2)
    p = {k: np.ascontiguousarray(np.concatenate([a[k], b[k]])) for k in INPUTS}
    ok, S_v, *terms = kernels.solved_one_via(*(p[k] for k in INPUTS))
    worst = closed_form_differences(ok, S_v, terms, p)  # asserts the domain and statuses equal
    inside = in_domain(p)
    bb = solve_batch({k: v[inside] for k, v in p.items()}, checked=True)
    bb = bb.subset(bb.status == "exact")
    _, _, _, L, _, C = kernels.prepared(bb.terms())
    raw = {"L": _ulps(terms[3][ok], L), "C": _ulps(terms[5][ok], C), "S_v": _ulps(S_v[ok], bb.S_v)}
    return {"cases": N, "ok": int(ok.sum()), "condition_eps": {k: float(v) for k, v in worst.items()},
            "ulps": {k: float(v.max()) for k, v in raw.items()},
            "differing": {k: float((v > 0).mean()) for k, v in raw.items()},
            "NUMBA_CPU_NAME": os.environ.get("NUMBA_CPU_NAME", "host"),
            "NPY_DISABLE_CPU_FEATURES": os.environ.get("NPY_DISABLE_CPU_FEATURES", "")}


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 200_000)))
