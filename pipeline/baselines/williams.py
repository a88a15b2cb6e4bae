"""Williams (2013): one polynomial through the via points, the article's comparison.

``q(t) = sum_k c_k t**k`` (k = 0..6) meets seven linear conditions: ``q(0) = q0``,
``q'(0) = q''(0) = 0``, ``q(t_v) = via``, ``q(t_s) = final``, ``q'(t_s) = q''(t_s) = 0``.
For 30 -> 180 -> 120, t_v = 1.5, t_s = 3 this is the article's eq. (27) exactly. Through
``k`` via points the polynomial has degree ``5 + k`` (:func:`williams_through`, docs/model.md
"13.x Baselines through k via points", eqs. 13.x.1-2): the rest-to-rest quintic plus
``u^3 (1 - u)^3 L(u)``, ``L`` of degree ``k - 1`` interpolating the via points, in ``u = t / t_s``.

As the ``williams`` baseline (:func:`run_williams`, vectorized over a group of cases) it runs at
the case's own times, or, in limits-first mode, stretched to its own shortest feasible duration
under the same limits (:func:`williams_shortest_duration`, closed form).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core.metrics import trajectory_metrics
from .case import BaselineCase
from .result import BaselineResult, recording_times
from .waypoints import via_arrays

__all__ = ["williams_coefficients", "williams_through", "EQ27", "polynomial_profile",
           "williams_shortest_duration", "PolynomialResult", "run_williams"]

#: The article's printed eq. (27), lowest degree first (it prints two decimals).
EQ27 = np.array([30.0, 0.0, 0.0, 282.22, -265.56, 85.19, -9.22])


def williams_coefficients(q0, via, final, t_v, t_s):
    """Coefficients ``c_0..c_6`` (last axis) of the Williams polynomial, vectorized over cases."""
    q0, via, final, t_v, t_s = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (q0, via, final, t_v, t_s))
    )
    k = np.arange(7)
    A = np.zeros(q0.shape + (7, 7))
    A[..., 0, 0] = 1.0
    A[..., 1, 1] = 1.0
    A[..., 2, 2] = 2.0
    A[..., 3, :] = t_v[..., None] ** k
    A[..., 4, :] = t_s[..., None] ** k
    A[..., 5, 1:] = k[1:] * t_s[..., None] ** (k[1:] - 1)
    A[..., 6, 2:] = k[2:] * (k[2:] - 1) * t_s[..., None] ** (k[2:] - 2)
    rhs = np.zeros(q0.shape + (7,))
    rhs[..., 0], rhs[..., 3], rhs[..., 4] = q0, via, final
    return np.linalg.solve(A, rhs[..., None])[..., 0]


#: In ``w = t / t_s - 1/2`` (on [-1/2, 1/2]): ``u^3 (1 - u)^3 = (1/4 - w^2)^3`` and the
#: rest-to-rest quintic ``h = 10 u^3 - 15 u^4 + 6 u^5 = 1/2 + 15/8 w - 5 w^3 + 6 w^5``, lowest
#: degree first (docs/model.md, "13.x Baselines through k via points").
_W = np.array([1 / 64, 0.0, -3 / 16, 0.0, 3 / 4, 0.0, -1.0])
_H = np.array([0.5, 15 / 8, 0.0, -5.0, 0.0, 6.0])


def williams_through(q0, via, final, t_v, t_s):
    """The Williams polynomial through ``k`` via points: ``(c, center)``, its coefficients
    ``c_0..c_(5+k)`` (last axis, lowest first) in ``t - center``; ``via``, ``t_v`` of shape
    ``(N, k)`` (times increasing inside ``(0, t_s)``), the others ``(N,)``.

    ``k = 1`` is :func:`williams_coefficients` (the article's eq. 27, same numbers; center 0).
    For ``k > 1``, in ``w = t / t_s - 1/2``: ``q = q0 + D h(w) + (1/4 - w^2)^3 L(w)``
    (``D = S_f - q0``) meets the six end conditions for any ``L`` of degree ``k - 1``, and the
    via conditions are ``L(w_j) = (theta_j - q0 - D h(w_j)) / (1/4 - w_j^2)^3``: a ``k x k``
    Vandermonde system in distinct nodes inside (-1/2, 1/2), one solution. The centered basis
    keeps the coefficients small: the conditions hold to ~1e-12 of the waypoints at k = 5 (the
    monomials in t: ~1e-8). ``center = t_s / 2``.
    """
    via, t_v = (np.atleast_2d(np.asarray(x, float)) for x in (via, t_v))
    q0, final, t_s = (np.broadcast_to(np.asarray(x, float), via.shape[:1]) for x in (q0, final, t_s))
    k = via.shape[1]
    if k == 1:
        return williams_coefficients(q0, via[:, 0], final, t_v[:, 0], t_s), np.zeros(via.shape[0])
    w = t_v / t_s[:, None] - 0.5
    D = final - q0
    h = 0.5 + w * (15 / 8 + w * w * (-5.0 + 6.0 * w * w))
    y = (via - q0[:, None] - D[:, None] * h) / (0.25 - w * w) ** 3
    L = np.linalg.solve(w[:, :, None] ** np.arange(k), y[..., None])[..., 0]  # (N, k)
    c = np.zeros((via.shape[0], 6 + k))
    c[:, 0] = q0
    c[:, :6] += D[:, None] * _H
    for m in range(k):  # (1/4 - w^2)^3 L: each coefficient of L times _W shifted by its degree
        c[:, m: m + 7] += L[:, m, None] * _W
    return c / t_s[:, None] ** np.arange(6 + k), 0.5 * t_s


def polynomial_profile(coefficients, t, order: int = 3):
    """Position and derivatives of polynomials (coefficients on the last axis, lowest first).

    ``coefficients`` of shape ``(N, K)`` and ``t`` of shape ``(N, M)`` give ``(order+1, N, M)``.
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(t, dtype=float)
    out = []
    for _ in range(order + 1):
        # Horner's scheme, broadcasting the coefficient axis against t's last axis
        y = np.zeros(np.broadcast_shapes(c.shape[:-1] + (1,), t.shape))
        for j in range(c.shape[-1] - 1, -1, -1):
            y = y * t + c[..., j : j + 1]
        out.append(y)
        c = c[..., 1:] * np.arange(1, c.shape[-1])
        if c.shape[-1] == 0:
            c = np.zeros(c.shape[:-1] + (1,))
    return np.stack(out)


def williams_shortest_duration(q0, via, final, t_v, t_s, v_max, a_max, j_max=None):
    """Closed form: the Williams polynomial stretched to its shortest feasible duration.

    Stretching by ``lam`` divides the peaks by ``lam, lam**2, lam**3``, so the shortest duration
    is ``t_s * max(v/v_max, sqrt(a/a_max), cbrt(j/j_max))`` (``j_max`` nan or None: no limit).
    ``via``, ``t_v`` of shape ``(N,)`` (one via point) or ``(N, k)`` (:func:`williams_through`).
    """
    q0, final, t_s = (np.atleast_1d(np.asarray(x, float)) for x in (q0, final, t_s))
    via, t_v = (np.asarray(x, float) for x in (via, t_v))
    if via.ndim == 2 and via.shape[1] > 1:  # smooth: the peaks over [0, t_s] in one side
        c, center = williams_through(q0, via, final, t_v, t_s)
        m = trajectory_metrics(lambda t, side: polynomial_profile(c, t - center[:, None]),
                               np.full(t_s.shape, np.nan), t_s, q0, np.full(t_s.shape, np.nan), final)
    else:
        via, t_v = (np.atleast_1d(x[:, 0] if x.ndim == 2 else x) for x in (via, t_v))
        c = williams_coefficients(q0, via, final, t_v, t_s)
        m = trajectory_metrics(lambda t, side: polynomial_profile(c, t), t_v, t_s, q0, via, final)
    j_max = np.asarray(np.nan if j_max is None else j_max, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = np.fmax(m["v_peak"] / np.asarray(v_max, float),
                      np.sqrt(m["a_peak"] / np.asarray(a_max, float)))
        lam = np.fmax(lam, np.cbrt(m["j_peak"] / j_max))
    return lam * t_s


@dataclass(frozen=True)
class PolynomialResult(BaselineResult):
    """A Williams polynomial as a baseline result: its coefficients (lowest first) in
    ``t - center`` (:func:`williams_through`) and the case's own times (``t_v_case``, one per
    via point, and ``t_s_case``: its recording samples are the homotopy's, stretched)."""

    coefficients: np.ndarray | None = None
    t_v_case: tuple = ()
    t_s_case: float = np.nan
    center: float = 0.0

    def evaluate(self, t, side=None) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return polynomial_profile(self.coefficients[None], t[None] - self.center)[:, 0]

    def sample_times(self, samples: int) -> np.ndarray:
        t_v = np.array(self.t_v_case, float)
        t = recording_times(t_v[:1], np.array([self.t_s_case]), samples)[0]
        return np.sort(np.concatenate([t, t_v[1:]])) * (self.duration / self.t_s_case)

    @staticmethod
    def evaluate_batch(results, t, side=None):  # smooth: no side
        center = np.array([r.center for r in results])[:, None]
        return polynomial_profile(np.stack([r.coefficients for r in results]), t - center)


def run_williams(cases: Sequence[BaselineCase]) -> list[BaselineResult]:
    """The ``williams`` baseline on a group of cases at once, through every via point (degree
    5 + k; ``"n/a"`` point to point)."""
    q0, final, t_s = (np.array([getattr(c, k) for c in cases], float) for k in ("q0", "final", "t_s"))
    via, t_v = via_arrays(cases)
    one = via.shape[1] == 1
    has_via = ~np.isnan(via[:, 0])
    T = t_s.copy()
    lim = np.array([c.limits_first for c in cases], bool) & has_via
    if lim.any():
        v, a, j = (np.array([getattr(c, k) for c in cases], float)[lim]
                   for k in ("v_max", "a_max", "j_max"))
        T[lim] = williams_shortest_duration(q0[lim], via[lim], final[lim], t_v[lim], t_s[lim], v, a, j)
    t_vw = t_v * T[:, None] / t_s[:, None]
    c, center = williams_through(q0[has_via], via[has_via], final[has_via], t_vw[has_via], T[has_via])
    out: list[BaselineResult] = []
    k = 0
    for i in range(len(cases)):
        if not has_via[i]:
            out.append(BaselineResult(status="n/a: point to point"))
            continue
        out.append(PolynomialResult(float(T[i]), "ok", via_time=float(t_vw[i, 0]) if one else np.nan,
                                    coefficients=c[k], t_v_case=tuple(map(float, t_v[i])),
                                    t_s_case=float(t_s[i]), center=float(center[k])))
        k += 1
    return out
