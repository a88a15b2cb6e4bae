"""The minimum-jerk spline: the motion of least ``int j^2 dt`` through the waypoints at the
waypoint times, at rest (v = a = 0) at both ends (Flash & Hogan 1985).

Its Euler-Lagrange equation is ``q^(6) = 0`` between waypoints: a quintic on each of the
``k + 1`` segments, C4 at the interior waypoints (the natural conditions of the variational
problem), so ``6 (k + 1)`` coefficients meet ``2 (k + 1)`` position, 4 end and ``4 k``
continuity conditions: one linear solve per case, vectorized over cases of one ``k``
(docs/model.md, "Fixed-time bounds").  Its integral of j^2 is closed form per piece.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

__all__ = ["MinJerkSpline", "min_jerk_spline"]

_P = np.arange(6)


def _falling(d):
    """``p! / (p - d)!`` for p = 0..5 (0 where p < d)."""
    return np.array([factorial(p) / factorial(p - d) if p >= d else 0.0 for p in _P])


@dataclass(frozen=True)
class MinJerkSpline:
    """Minimum-jerk splines of ``N`` cases: ``times`` (N, k + 2) and quintic coefficients
    ``c`` (N, k + 1, 6) in the local time ``t - times[:, j]`` of each piece."""

    times: np.ndarray
    c: np.ndarray

    def profile(self, t, i: int = 0) -> np.ndarray:
        """Position, velocity, acceleration, jerk of case ``i`` at ``t``: ``(4, M)``."""
        t = np.atleast_1d(np.asarray(t, float))
        tt = self.times[i]
        j = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 2)
        x = t - tt[j]
        c = self.c[i, j]                                              # (M, 6)
        out = np.empty((4, t.size))
        for d in range(4):
            out[d] = np.sum(c * _falling(d) * x[:, None] ** np.maximum(_P - d, 0), axis=1)
        return out

    def jerk_cost(self) -> np.ndarray:
        """``int_0^t_s j^2 dt`` of every case, closed form per piece: (N,)."""
        L = np.diff(self.times, axis=1)                               # (N, P)
        e = self.c[..., 3:] * _falling(3)[3:]                         # j = e0 + e1 x + e2 x^2
        a = np.arange(3)
        powers = a[:, None] + a[None, :] + 1
        return np.einsum("npa,npb,npab->n", e, e, L[..., None, None] ** powers / powers)


def min_jerk_spline(times, positions) -> MinJerkSpline:
    """The minimum-jerk splines through ``positions`` (N, k + 2) at ``times`` (N, k + 2)
    (``times[:, 0]`` the start), at rest at both ends; raises on singular systems only
    (non-increasing times)."""
    tt, p = (np.atleast_2d(np.asarray(x, float)) for x in (times, positions))
    N, P = tt.shape[0], tt.shape[1] - 1
    T = tt[:, -1:] - tt[:, :1]
    L = np.diff(tt, axis=1) / T                                       # scaled pieces
    A = np.zeros((N, 6 * P, 6 * P))
    rhs = np.zeros((N, 6 * P))
    row = 0
    for j in range(P):
        cols = slice(6 * j, 6 * j + 6)
        A[:, row, 6 * j] = 1.0                                        # q(0) = p_j
        rhs[:, row] = p[:, j]
        A[:, row + 1, cols] = L[:, j, None] ** _P                     # q(L) = p_(j+1)
        rhs[:, row + 1] = p[:, j + 1]
        row += 2
    A[:, row, 1] = A[:, row + 1, 2] = 1.0                             # v = a = 0 at t = 0
    row += 2
    last = slice(6 * (P - 1), 6 * P)
    for d in (1, 2):                                                  # v = a = 0 at t_s
        A[:, row, last] = _falling(d) * L[:, -1, None] ** np.maximum(_P - d, 0)
        row += 1
    for j in range(P - 1):                                            # C4 at interior knots
        for d in range(1, 5):
            A[:, row, 6 * j: 6 * j + 6] = _falling(d) * L[:, j, None] ** np.maximum(_P - d, 0)
            A[:, row, 6 * (j + 1) + d] = -factorial(d)
            row += 1
    c = np.linalg.solve(A, rhs[..., None])[..., 0].reshape(N, P, 6)
    return MinJerkSpline(tt, c / T[:, :, None] ** _P)
