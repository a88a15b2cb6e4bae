"""Limits-first mode: the shortest duration that respects joint limits |v|, |a| (and |j|).

A study may give ``v_max, a_max`` (optionally ``j_max``) instead of a fixed duration; ``t_s``
and ``t_v`` then only set the ratio ``t_v / t_s`` and the starting scale.  Both times are scaled
together by ``lam`` and the smallest feasible ``lam`` is sought.

- The Williams polynomial is time-scalable: stretching it by ``lam`` divides its peaks by
  ``lam, lam**2, lam**3``, so its shortest feasible duration is closed form,
  ``t_s * max(v/v_max, sqrt(a/a_max), cbrt(j/j_max))``
  (:func:`pipeline.baselines.williams.williams_shortest_duration`).
- The homotopy trajectory is not (the ``- 1`` in ``g_T`` makes the method depend on the time
  unit), and shorter durations also tighten the pole bound.  Its shortest duration is found on a
  geometric grid of ``lam`` (``GRID`` points over ``[1/32, 32]``, vectorized over cases), then
  refined by bisection between the last infeasible and the first feasible grid point.  If
  feasibility is not monotone in ``lam`` this finds the smallest feasible grid cell, not
  necessarily the global minimum; the status says when the range ends are hit.
Shape rules (``a_v = "c1"`` ...) are re-resolved at every scaled duration.
"""

from __future__ import annotations

import numpy as np

from .core import shapes
from .core.domain import INPUTS, DomainError, in_domain
from .core.solvers import solve_batch

__all__ = ["GRID", "shortest_duration"]

GRID = np.geomspace(1.0 / 32.0, 32.0, 61)
_SLACK = 1e-9  # relative slack on the limits (rounding of the peaks)


def _resolve(p: dict, rules: dict) -> tuple[dict, np.ndarray]:
    """Apply shape rules at the (scaled) times; returns parameters and a validity mask."""
    p = {k: v.copy() for k, v in p.items()}
    ok = np.ones(p["t_s"].shape, bool)
    for i in range(p["t_s"].size):
        for rule in dict.fromkeys(r for r in (rules[k][i] for k in rules) if r):
            keys, shape = shapes.RULE_SHAPES[rule]
            try:
                values = shape({k: p[k][i] for k in p})
            except DomainError:
                ok[i] = False
                continue
            for k, value in zip(keys, values, strict=True):
                p[k][i] = value
    return p, ok & in_domain(p)


def _feasible(p, rules, lam, v_max, a_max, j_max):
    """Feasibility of every case scaled by ``lam`` (arrays of shape (N,)), and the parameters."""
    q = dict(p)
    q["t_s"] = p["t_s"] * lam
    q["t_v"] = p["t_v"] * lam
    q, ok = _resolve(q, rules)
    feasible = np.zeros(lam.shape, bool)
    if ok.any():
        b = solve_batch({k: v[ok] for k, v in q.items()})
        good = b.status == "exact"
        if good.any():
            bb = b.subset(good)
            m = bb.metrics(targets=("v_peak", "a_peak", "j_peak"))  # the same peaks, to the bit
            lim = (1 + _SLACK)
            fit = (m["v_peak"] <= v_max[ok][good] * lim) & (m["a_peak"] <= a_max[ok][good] * lim)
            fit &= np.isnan(j_max[ok][good]) | (m["j_peak"] <= j_max[ok][good] * lim)
            idx = np.flatnonzero(ok)[good]
            feasible[idx] = fit
    return feasible, q


def shortest_duration(inputs: dict, rules: dict, v_max, a_max, j_max=None, bisections: int = 30):
    """Shortest ``t_s`` (with ``t_v / t_s`` fixed) meeting the limits, per case.

    Parameters
    ----------
    inputs : dict of arrays (N,)
        Model inputs as in :func:`pipeline.solve_batch`; ``t_s, t_v`` give the ratio and scale.
    rules : dict of arrays (N,) of str
        Shape rules per parameter (``"a_v": "c1"`` ...; ``""`` for none), re-resolved per scale.
    v_max, a_max, j_max : array_like (N,)
        Limits; ``j_max`` NaN (or None) means no jerk limit.

    Returns
    -------
    scale : ndarray (N,)
        The factor ``lam`` applied to ``t_s`` and ``t_v`` (NaN if none found).
    params : dict of arrays (N,)
        The inputs at that scale (rules resolved).
    status : ndarray (N,) of str
        ``"ok"``, ``"no feasible duration in [t_s/32, 32 t_s]"`` or
        ``"feasible at t_s/32 (lower end of the search)"``.
    """
    p = {k: np.asarray(inputs[k], float) for k in INPUTS}
    N = p["t_s"].size
    rules = {k: np.asarray(rules.get(k, np.full(N, "")), object) for k in ("a", "a_v", "n", "n_v")}
    v_max = np.broadcast_to(np.asarray(v_max, float), (N,))
    a_max = np.broadcast_to(np.asarray(a_max, float), (N,))
    j_max = np.broadcast_to(np.asarray(np.nan if j_max is None else j_max, float), (N,))
    G = GRID.size
    rep = {k: np.repeat(v, G) for k, v in p.items()}
    rrep = {k: np.repeat(v, G) for k, v in rules.items()}
    lam = np.tile(GRID, N)
    feas, _ = _feasible(rep, rrep, lam, *(np.repeat(x, G) for x in (v_max, a_max, j_max)))
    feas = feas.reshape(N, G)
    first = np.where(feas.any(1), feas.argmax(1), -1)
    status = np.full(N, "ok", object)
    status[first < 0] = f"no feasible duration in [t_s/{1 / GRID[0]:g}, {GRID[-1]:g} t_s]"
    status[first == 0] = f"feasible at t_s/{1 / GRID[0]:g} (lower end of the search)"
    lo = np.where(first > 0, GRID[np.maximum(first - 1, 0)], np.nan)
    hi = np.where(first >= 0, GRID[np.maximum(first, 0)], np.nan)
    refine = first > 0
    for _ in range(bisections):
        if not refine.any():
            break
        mid = np.sqrt(lo * hi)
        f, _ = _feasible({k: v[refine] for k, v in p.items()}, {k: v[refine] for k, v in rules.items()},
                         mid[refine], v_max[refine], a_max[refine], j_max[refine])
        h, lw = hi[refine], lo[refine]
        hi[refine] = np.where(f, mid[refine], h)
        lo[refine] = np.where(f, lw, mid[refine])
    scale = hi
    ok = np.isfinite(scale)
    params = {k: v.copy() for k, v in p.items()}
    if ok.any():
        _, q = _feasible({k: v[ok] for k, v in p.items()}, {k: v[ok] for k, v in rules.items()},
                         scale[ok], v_max[ok], a_max[ok], j_max[ok])
        for k in INPUTS:
            params[k][ok] = q[k]
    return scale, params, status
