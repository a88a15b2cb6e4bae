"""Williams (2013): one sixth-order polynomial through a via point, the article's comparison.

``q(t) = sum_k c_k t**k`` (k = 0..6) meets seven linear conditions: ``q(0) = q0``,
``q'(0) = q''(0) = 0``, ``q(t_v) = via``, ``q(t_s) = final``, ``q'(t_s) = q''(t_s) = 0``.
For 30 -> 180 -> 120, t_v = 1.5, t_s = 3 this is the article's eq. (27) exactly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["williams_coefficients", "EQ27", "polynomial_profile"]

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
