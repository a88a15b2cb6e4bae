"""Williams (2013): one sixth-order polynomial through a via point, the article's comparison.

``q(t) = sum_k c_k t**k`` (k = 0..6) meets seven linear conditions: ``q(0) = q0``,
``q'(0) = q''(0) = 0``, ``q(t_v) = via``, ``q(t_s) = final``, ``q'(t_s) = q''(t_s) = 0``.
For 30 -> 180 -> 120, t_v = 1.5, t_s = 3 this is the article's eq. (27) exactly.

As the ``williams`` baseline (:func:`run_williams`, vectorized over a group of cases) it runs at
the case's own times, or, in limits-first mode, stretched to its own shortest feasible duration
under the same limits (:func:`williams_shortest_duration`, closed form).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..metrics import trajectory_metrics
from .case import BaselineCase
from .result import BaselineResult, recording_times

__all__ = ["williams_coefficients", "EQ27", "polynomial_profile", "williams_shortest_duration",
           "PolynomialResult", "run_williams"]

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
    """
    q0, via, final, t_v, t_s = (np.atleast_1d(np.asarray(x, float)) for x in (q0, via, final, t_v, t_s))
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
    """A Williams polynomial as a baseline result: its coefficients (lowest first) and the case's
    own times (``t_v_case, t_s_case``: its recording samples are the homotopy's, stretched)."""

    coefficients: np.ndarray | None = None
    t_v_case: float = np.nan
    t_s_case: float = np.nan

    def evaluate(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return polynomial_profile(self.coefficients[None], t[None])[:, 0]

    def sample_times(self, samples: int) -> np.ndarray:
        t = recording_times(np.array([self.t_v_case]), np.array([self.t_s_case]), samples)[0]
        return t * (self.duration / self.t_s_case)

    @staticmethod
    def evaluate_batch(results, t):
        return polynomial_profile(np.stack([r.coefficients for r in results]), t)


def run_williams(cases: Sequence[BaselineCase]) -> list[BaselineResult]:
    """The ``williams`` baseline on a group of cases at once (``"n/a"`` point to point)."""
    q0, via, final, t_v, t_s = (np.array([getattr(c, k) for c in cases], float)
                                for k in ("q0", "via", "final", "t_v", "t_s"))
    has_via = ~np.isnan(via)
    T = t_s.copy()
    lim = np.array([c.limits_first for c in cases], bool) & has_via
    if lim.any():
        v, a, j = (np.array([getattr(c, k) for c in cases], float)[lim]
                   for k in ("v_max", "a_max", "j_max"))
        T[lim] = williams_shortest_duration(q0[lim], via[lim], final[lim], t_v[lim], t_s[lim], v, a, j)
    t_vw = t_v * T / t_s
    c = williams_coefficients(q0[has_via], via[has_via], final[has_via], t_vw[has_via], T[has_via])
    out: list[BaselineResult] = []
    k = 0
    for i in range(len(cases)):
        if not has_via[i]:
            out.append(BaselineResult(status="n/a: point to point"))
            continue
        out.append(PolynomialResult(float(T[i]), "ok", via_time=float(t_vw[i]), coefficients=c[k],
                                    t_v_case=float(t_v[i]), t_s_case=float(t_s[i])))
        k += 1
    return out
