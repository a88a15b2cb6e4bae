"""The jerk cost ``int_0^t_end j(t)^2 dt`` of trajectories, vectorized over cases, by composite
Gauss-Legendre quadrature on the pieces where the motion is smooth (docs/model.md, "10. Metrics").

A piece is an interval between consecutive breaks (``0``, the via times, the knots of a piecewise
motion, ``t_end``): its jerk has no jump inside, so the quadrature converges on it.

- **Piecewise polynomials** (:data:`POLYNOMIAL`): one sub-interval per piece with
  :data:`NODES` nodes, exact for ``j^2`` up to degree ``2 NODES - 1`` (a polynomial motion of
  degree ``NODES + 2``: Williams' through 17 via points, ruckig's cubics).
- **Sums of held unit steps** (:data:`GRADED`, the homotopy): ``P(t; T, m, b)`` rises like
  ``m^(-T / t)``, so a base near 1 puts a jerk spike within ``t ~ T ln m`` of the piece's
  start (and the end term's within ``t ~ t_s ln n`` of 0, inside a later piece); each piece
  [lo, hi] is cut at points graded towards its start (``hi 2^-i``, ``i <= DYADIC``, in the
  piece from t = 0; ``LOG_UNIFORM`` log-uniform ones in a later piece: a term's features there
  scale with ``t``) and into ``UNIFORM`` equal parts, and the whole motion is cut at points
  graded towards each term's pole point (:func:`pole_cuts`: a shape near its pole bound puts
  a bump at ``sqrt(T)``, or at ``T`` for ``T < 1``, as narrow as ~2^-15 of it);
  :data:`NODES` nodes on each part (1,440 a case of one via point).

The nodes are interior to their pieces: a profile function's side at a break never matters.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["NODES", "UNIFORM", "DYADIC", "DYADIC_STEP", "LOG_UNIFORM", "POLYNOMIAL", "GRADED",
           "POLE_OFFSETS", "pole_cuts", "nodes", "integrate"]

#: Gauss-Legendre nodes per sub-interval.
NODES = 20
#: Equal parts of a smooth piece; cuts graded towards its start: in a piece from t = 0 at
#: ``hi 2^-i`` (every ``DYADIC_STEP``-th i up to ``DYADIC``: 2^-39 ~ 2e-12 of it), log-uniform
#: ones in a later piece.
UNIFORM, DYADIC, LOG_UNIFORM = 8, 40, 8
DYADIC_STEP = 2
#: The sub-interval rules: one part per piece; the graded mesh of a smooth piece.
POLYNOMIAL, GRADED = "polynomial", "graded"
#: Cuts graded towards each term's pole point ``c`` (:func:`pole_cuts`): at ``c (1 +- 2^-i)``,
#: ``i = 3, 6, ..., 21``, for a term of duration ``T >= 1`` (``c = sqrt(T)``), at ``c (1 - 2^-i)``,
#: ``i = 3, 6, ..., 42``, for ``T < 1`` (``c = T``): 14 a term.
POLE_OFFSETS = (np.concatenate([-(2.0 ** -np.arange(3, 22, 3)), 2.0 ** -np.arange(3, 22, 3)]),
                -(2.0 ** -np.arange(3, 43, 3)))


@functools.lru_cache(maxsize=8)
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1], made once; never written to."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1.0) / 2.0, w / 2.0


def _edges(lo, hi, kind, first):
    """The sub-interval ends of pieces [lo, hi] (N,) -> (N, E), sorted: their ends alone
    (:data:`POLYNOMIAL`), or (:data:`GRADED`) ``UNIFORM`` equal parts and cuts graded towards
    the start: ``hi 2^-i`` in the ``first`` piece (from t = 0; ``i`` from the first below the
    equal parts' spacing to ``DYADIC`` in steps of ``DYADIC_STEP``),
    ``LOG_UNIFORM`` ones between ``lo`` and ``hi`` in a later one (a term's features there scale
    with ``t`` itself)."""
    lo, hi = lo[:, None], hi[:, None]
    if kind == POLYNOMIAL:
        return np.concatenate([lo, hi], axis=1)
    u = np.linspace(0.0, 1.0, UNIFORM + 1)
    if first:
        graded = hi * 2.0 ** -np.arange(UNIFORM.bit_length(), DYADIC + 1, DYADIC_STEP)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(lo > 0, hi / lo, 1.0)
        graded = lo * ratio ** (np.arange(1, LOG_UNIFORM + 1) / (LOG_UNIFORM + 1))
    return np.sort(np.concatenate([lo + (hi - lo) * u, graded], axis=1), axis=1)


def pole_cuts(T, offsets=POLE_OFFSETS) -> np.ndarray:
    """Cuts (N, K x 14) graded towards the points where the terms of durations ``T`` (N, K) peak
    when their shape is near its pole bound: ``g_T(t) = t + T/t - 1`` is least on ``(0, T]`` at
    ``c = sqrt(T)`` (``T >= 1``) or at ``c = T``, so a shape ``gap`` below the bound puts a jerk
    bump of half-width ``~sqrt(gap sqrt(T))`` (``~gap T / (1 - T)``) there: down to ~2^-15 of
    ``c`` (2^-30) in the numerical domain, inside the deepest cut (``offsets``: the relative
    cuts for ``T >= 1`` and for ``T < 1``, as :data:`POLE_OFFSETS`, of one length)."""
    T = np.asarray(T, float)
    wide = T >= 1.0
    c = np.where(wide, np.sqrt(np.maximum(T, 1.0)), T)[..., None]
    cuts = c * (1.0 + np.where(wide[..., None], *offsets))
    return cuts.reshape(T.shape[0], -1)


def nodes(breaks, kind: str, n: int = NODES, poles=POLE_OFFSETS) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature nodes ``t`` and weights ``w`` (N, M) on the pieces between consecutive
    ``breaks`` (N, P + 1), sorted per row (NaN breaks last: the pieces next to them have weight 0
and nodes at the last break, so every row of nodes is sorted);
    ``n`` Gauss-Legendre nodes on every sub-interval of :func:`_edges` (:data:`GRADED`: and of
    the terms' :func:`pole_cuts`, ``poles`` their relative offsets; a term's duration is a break)."""
    breaks = np.asarray(breaks, float)
    ok = np.isfinite(breaks[:, :-1]) & np.isfinite(breaks[:, 1:])
    last = np.fmax.reduce(breaks, axis=1)[:, None]  # empty pieces at the end: the nodes stay sorted
    lo = np.where(ok, breaks[:, :-1], last)
    hi = np.where(ok, breaks[:, 1:], last)
    x, w = _gauss(n)
    edges = [_edges(lo[:, p], hi[:, p], kind, p == 0) for p in range(lo.shape[1])]
    if kind == GRADED:  # one mesh over every piece (the breaks among its edges) and the terms'
        # pole points (a term's duration is a break: breaks[:, 1:])
        cuts = pole_cuts(np.where(np.isfinite(breaks[:, 1:]), breaks[:, 1:], last), poles)
        edges = [np.sort(np.concatenate([*edges, np.clip(cuts, lo[:, :1], last)], axis=1), axis=1)]
    t, wt = [], []
    for e in edges:
        width = np.diff(e, axis=1)[..., None]
        t.append((e[:, :-1, None] + width * x).reshape(len(breaks), -1))
        wt.append((width * w).reshape(len(breaks), -1))
    return np.concatenate(t, axis=1), np.concatenate(wt, axis=1)


def integrate(jerk, w) -> np.ndarray:
    """``sum w j^2`` per case (N,) from the jerk ``jerk`` at the nodes (N, M) of :func:`nodes`."""
    j = np.where(w > 0, jerk, 0.0)  # nodes of empty pieces: whatever the profile gives there
    return np.einsum("nm,nm,nm->n", w, j, j)
