"""The IOSTV-HF trajectory model (Quiñonez et al. 2023), as ``docs/model.md`` states it.

Every function is pure and broadcasts over its arguments, so one call evaluates a batch of
cases (parameters of shape ``(N, 1)``) on their time grids (``(N, M)``).  Profiles are returned
as arrays of shape ``(order + 1, ...)``: position, velocity, acceleration, jerk.

The unit homotopy step of duration ``T`` and shape ``(m, b)`` is

    P(t; T, m, b) = m**(t - T) |m**T - m**b| / |m**g - m**b|,   g = t + T/t - 1,

with ``P(T) = 1`` and ``P(0) = 0``.  It is evaluated in log space,

    h = log P = (1 - T/t) ln m + log(1 - m**(b - T)) - log(1 - exp(-u)),   u = (g - b) ln m,

so that ``m**g`` never overflows (n = 125 already overflows at t = 0.02), and the derivatives
follow in closed form from ``P' = P h'``, ``P'' = P (h'' + h'**2)``,
``P''' = P (h''' + 3 h' h'' + h'**3)`` (the 4th and 5th, which the metrics' Newton refinement
of the jerk needs, the same way: docs/model.md, "8. Numerics").  Where ``ln m * T / t >= 1e4`` the
step and all its derivatives are below ``exp(-9000)`` times a polynomial in ``1/t``: exactly 0 in float64.
"""

from __future__ import annotations

import numpy as np

_EPS = float(np.finfo(float).eps)

__all__ = [
    "unit_step",
    "log_step_norm",
    "via_point_terms",
    "point_to_point",
    "via_point",
    "via_points",
    "via_points_terms",
    "contraction_rate",
    "contraction_rates",
    "step_matrix",
    "step_rounding",
    "rounding_matrix",
    "fixed_point",
    "zeta",
    "via_jumps",
    "time_scaled",
]

#: Below this ``t / (T ln m)`` the step underflows to 0 with all its derivatives.
_DEAD = 1e-4


def _log1mexp(u):
    """``log(1 - exp(-u))`` for ``u > 0``, accurate for small and large ``u``.

    Both branches are evaluated everywhere; the one not taken may divide by zero (silenced).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(u < np.log(2.0), np.log(-np.expm1(-u)), np.log1p(-np.exp(-u)))


def unit_step(t, T, m, b, order: int = 3):
    """Unit homotopy step ``P(t; T, m, b)`` and its first ``order`` time derivatives.

    Parameters
    ----------
    t : array_like
        Times; ``P`` is defined on ``(0, T]`` and held (0 before, 1 after) outside it.
    T, m, b : array_like
        Duration, base (``m > 1``) and shape (below :func:`pipeline.core.domain.pole_bound` of ``T``).
    order : int
        Highest derivative returned, 0 to 5 (4 and 5 for Newton steps on peaks of the jerk).

    Returns
    -------
    ndarray, shape ``(order + 1,) + broadcast shape``
    """
    if order not in (0, 1, 2, 3, 4, 5):
        raise ValueError(f"order = {order!r}: allowed 0 to 5")
    t, T, m, b = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (t, T, m, b)))
    L = np.log(m)
    after = t > T
    dead = (t <= 0) | (t < _DEAD * L * T)
    ts = np.where(dead | after, T, t)  # evaluate at safe points, mask afterwards
    C = _log1mexp((T - b) * L)
    # g - b = (t - b) + (T - t)/t: no cancellation of the "- 1" against T/t near t = T, so a
    # short term (T << 1) keeps its relative accuracy and P(T) = 1 exactly
    u = ((ts - b) + (T - ts) / ts) * L
    h = (1.0 - T / ts) * L + C - _log1mexp(u)
    P = np.exp(h)
    out = [np.where(dead, 0.0, np.where(after, 1.0, P))]
    if order == 0:
        return np.stack(out)
    # w = 1 / (exp(u) - 1): derivatives of -log(1 - exp(-u)) are -w, w(1+w), -w(1+w)(1+2w)
    w = np.exp(-u) / -np.expm1(-u)
    LT = L * T
    inv = 1.0 / ts
    u1 = L * (1.0 - T * inv**2)
    h1 = LT * inv**2 - w * u1
    derivs = [P * h1]
    if order >= 2:
        u2 = 2.0 * LT * inv**3
        w2 = w * (1.0 + w)
        h2 = -2.0 * LT * inv**3 + w2 * u1**2 - w * u2
        derivs.append(P * (h2 + h1**2))
        if order >= 3:
            u3 = -6.0 * LT * inv**4
            w3 = -w2 * (1.0 + 2.0 * w)
            h3 = 6.0 * LT * inv**4 + w3 * u1**3 + 3.0 * w2 * u1 * u2 - w * u3
            derivs.append(P * (h3 + 3.0 * h1 * h2 + h1**3))
        if order >= 4:
            derivs += _higher(P, LT, inv, u1, u2, u3, w, w2, w3, h1, h2, h3, order)
    out += [np.where(dead | after, 0.0, d) for d in derivs]
    return np.stack(out)


def _higher(P, LT, inv, u1, u2, u3, w, w2, w3, h1, h2, h3, order):
    """``P`` (and ``P'`` for order 5) from the lower terms of :func:`unit_step`: Faa di
    Bruno on ``-log(1 - exp(-u))`` (derivatives ``-w, w2, w3, w4, w5`` in u) and ``P = exp(h)``."""
    u4 = 24.0 * LT * inv**5
    w4 = w2 * (1.0 + 6.0 * w2)
    h4 = -u4 + w4 * u1**4 + 6.0 * w3 * u1**2 * u2 + w2 * (3.0 * u2**2 + 4.0 * u1 * u3) - w * u4
    out = [P * (h4 + 4.0 * h1 * h3 + 3.0 * h2**2 + 6.0 * h1**2 * h2 + h1**4)]
    if order == 5:
        u5 = -120.0 * LT * inv**6
        w5 = w3 * (1.0 + 12.0 * w2)
        h5 = (-u5 + w5 * u1**5 + 10.0 * w4 * u1**3 * u2 + w3 * (15.0 * u1 * u2**2 + 10.0 * u1**2 * u3)
              + w2 * (10.0 * u2 * u3 + 5.0 * u1 * u4) - w * u5)
        out.append(P * (h5 + 5.0 * h1 * h4 + 10.0 * h2 * h3 + 10.0 * h1**2 * h3 + 15.0 * h1 * h2**2
                        + 10.0 * h1**3 * h2 + h1**5))
    return out


def log_step_norm(T, m, b):
    """``ln(1 - m**(b - T))``: the constant of ``h = log P`` (docs/model.md, "8. Numerics")."""
    T, m, b = (np.asarray(x, dtype=float) for x in (T, m, b))
    return _log1mexp((T - b) * np.log(m))


def via_point_terms(q0, S_v, final, t_v, t_s, n, a, n_v, a_v):
    """The trajectory of :func:`via_point` (or, where ``t_v`` is NaN, :func:`point_to_point`) as a
    sum of held unit steps, ``S(t) = q0 + sum_i c_i P(min(t, T_i); T_i, m_i, b_i)`` (eqs. 7-8).

    Returns ``(q0, c, T, m, b)``: ``q0`` of shape ``(N,)``, the others ``(N, 2)`` with the via
    term first and the end term last; point-to-point rows have ``c = 0`` and harmless parameters
    for the via term (as :func:`pipeline.core.solvers.solve_batch`'s profiles use).
    """
    q0, S_v, final, t_v, t_s, n, a, n_v, a_v = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(x, dtype=float)) for x in (q0, S_v, final, t_v, t_s, n, a, n_v, a_v)))
    return via_points_terms(q0, S_v[:, None], final, t_v[:, None], t_s, n, a, n_v[:, None],
                            a_v[:, None])


def via_points_terms(q0, S, final, t_v, t_s, n, a, n_v, a_v):
    """``k`` via points as a sum of ``k + 1`` held unit steps (docs/model.md, "13. Several via
    points"): ``S(t) = q0 + sum_i (S_i - S_(i-1)) P(min(t, t_i); t_i, n_i, a_i)
    + (S_f - S_k) P(t; t_s, n, a)``.

    ``S, t_v, n_v, a_v`` have shape ``(N, k)``, the others ``(N,)``.  Returns ``(q0, c, T, m, b)``,
    ``q0`` (N,) and the others ``(N, k + 1)``, the end term last; a row whose ``t_v`` is NaN is
    point to point (``c = 0`` and harmless parameters for its via terms).
    """
    q0, final, t_s, n, a = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(x, dtype=float)) for x in (q0, final, t_s, n, a)))
    S, t_v, n_v, a_v = (np.asarray(x, dtype=float) for x in (S, t_v, n_v, a_v))
    via = ~np.isnan(t_v[:, :1])
    S = np.where(via, S, q0[:, None])
    c = np.diff(np.concatenate([q0[:, None], S, final[:, None]], axis=1), axis=1)
    T = np.concatenate([np.where(via, t_v, 0.5 * t_s[:, None]), t_s[:, None]], axis=1)
    m = np.concatenate([np.where(via, n_v, 2.0), n[:, None]], axis=1)
    b = np.concatenate([np.where(via, a_v, 0.0), a[:, None]], axis=1)
    return q0, c, T, m, b


def point_to_point(t, q0, final, t_s, n, a, order: int = 3):
    """Point-to-point trajectory, eqs. (1) and (3): ``S = q0 + (S_f - q0) P(t; t_s, n, a)``."""
    P = unit_step(t, t_s, n, a, order)
    q0 = np.asarray(q0, dtype=float)
    out = (np.asarray(final, dtype=float) - q0) * P
    out[0] += q0
    return out


def via_point(t, q0, S_v, final, t_v, t_s, n, a, n_v, a_v, order: int = 3, side: str = "left"):
    """Via-point trajectory, eqs. (7)-(8), for the feedback value ``S_v``.

    ``S = q0 + (S_v - q0) P(min(t, t_v); t_v, n_v, a_v) + (S_f - S_v) P(t; t_s, n, a)``: the via
    term is held after ``t_v``, so ``S(t_s) = S_f`` for every ``S_v``.  At ``t = t_v`` the
    derivatives are the left limits (``side="left"``, the article's ``0 < t <= t_v`` branch) or
    the right limits (``side="right"``).
    """
    return via_points(t, q0, [S_v], final, [t_v], t_s, n, a, [n_v], [a_v], order, side)


def via_points(t, q0, S, final, t_v, t_s, n, a, n_v, a_v, order: int = 3, side: str = "left"):
    """``k`` via points (docs/model.md, "13. Several via points"): ``S, t_v, n_v, a_v`` are
    sequences of ``k`` values (each broadcasting with ``t``), ``S_0 = q0``:

        S(t) = q0 + sum_i (S_i - S_(i-1)) P(min(t, t_i); t_i, n_i, a_i) + (S_f - S_k) P(t; t_s, n, a).

    Term ``i`` is held after ``t_i``; at ``t = t_i`` its derivatives are the left limits
    (``side="left"``) or zero (``side="right"``).  ``k = 1`` is :func:`via_point`.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side = {side!r}: allowed 'left', 'right'")
    t = np.asarray(t, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    start, out = q0, None
    for S_i, t_i, n_i, a_i in zip(S, t_v, n_v, a_v, strict=True):
        t_i, S_i = np.asarray(t_i, dtype=float), np.asarray(S_i, dtype=float)
        V = unit_step(np.minimum(t, t_i), t_i, n_i, a_i, order)
        if order > 0:
            held = (t > t_i) if side == "left" else (t >= t_i)
            V[1:] = np.where(held, 0.0, V[1:])
        term = (S_i - start) * V
        out = term if out is None else out + term
        start = S_i
    E = unit_step(t, t_s, n, a, order)
    out = out + (np.asarray(final, dtype=float) - start) * E
    out[0] += q0
    return out


def contraction_rate(t_v, t_s, n, a):
    """``r = P(t_v; t_s, n, a)``: ``S(t_v) = S_v + r (S_f - S_v)``; the rate of iteration (9)."""
    return unit_step(t_v, t_s, n, a, order=0)[0]


def contraction_rates(t_v, t_s, n, a, n_v, a_v):
    """``r_j = P(t_j; T_(j+1))`` of ``k`` via points, the diagonal of the triangular system
    (docs/model.md, "13. Several via points"): the next term's time and shape, the end term's
    for ``j = k``.  ``t_v, n_v, a_v`` of shape ``(N, k)``, the others ``(N,)``; returns ``(N, k)``.
    ``k = 1`` is :func:`contraction_rate`."""
    return np.stack([P[j + 1] for j, P in enumerate(step_matrix(t_v, t_s, n, a, n_v, a_v))], axis=1)


def _matrix(f, t_v, t_s, n, a, n_v, a_v):
    """``f(t_j, T_i, m_i, b_i)`` for every via time ``t_j`` and every later term ``i > j``."""
    t_v, n_v, a_v = (np.asarray(x, dtype=float) for x in (t_v, n_v, a_v))
    k = t_v.shape[1]
    col = [tuple(np.ascontiguousarray(x[:, i]) for x in (t_v, n_v, a_v)) for i in range(k)]
    col.append((np.asarray(t_s, float), np.asarray(n, float), np.asarray(a, float)))
    return [{i: f(col[j][0], *col[i]) for i in range(j + 1, k + 1)} for j in range(k)]


def step_matrix(t_v, t_s, n, a, n_v, a_v):
    """``P(t_j; T_i)`` for every via time ``t_j`` and every later term ``i > j`` (term ``k`` is
    the end term): a list over ``j`` of dicts ``{i: (N,)}``; shapes as :func:`contraction_rates`.

    ``S(t_j) = S_j + sum_(i > j) (S_i - S_(i-1)) P(t_j; T_i)`` (``S_k`` the final position)."""
    return _matrix(lambda t, T, m, b: unit_step(t, T, m, b, order=0)[0], t_v, t_s, n, a, n_v, a_v)


def step_rounding(t, T, m, b):
    """A bound on the relative error of ``P(t; T, m, b)`` as :func:`unit_step` rounds it, beyond
    ``RATE_ROUNDING`` (docs/model.md, 6, "The check after solving"): ``eps`` times the magnitudes that
    ``h = log P`` sums, ``L T / t + 2 |C| + 2 |log(1 - e^-u)|``, and the rounding of ``u`` through
    ``w = 1 / (e^u - 1)``, ``w L (|t - b| + (T - t) / t + |T - b|)``; 0 where the step is held.

    Near ``r = 1`` the closed form ``S_v = (theta_v - r S_f) / (1 - r)`` makes ``|S_v - S_f|``
    large, and this error of ``r`` times it is the via point's miss that an evaluation sharing
    the rounded ``r`` cannot see: with ``ln n = 675``, ``L T / t`` alone is 675 (``1 - T/t``
    cancels), where the constant bound (4 eps) let misses of 14x the tolerance pass as exact."""
    t, T, m, b = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (t, T, m, b)))
    L = np.log(m)
    held = (t <= 0) | (t < _DEAD * L * T) | (t >= T)
    with np.errstate(all="ignore"):
        ts = np.where(held, T, t)
        C = _log1mexp((T - b) * L)
        u = ((ts - b) + (T - ts) / ts) * L
        w = np.exp(-u) / -np.expm1(-u)
        bound = _EPS * (L * T / ts + 2.0 * np.abs(C) + 2.0 * np.abs(_log1mexp(u))
                        + w * L * (np.abs(ts - b) + (T - ts) / ts + np.abs(T - b)))
    return np.where(held, 0.0, np.where(np.isfinite(bound), bound, np.inf))


def rounding_matrix(t_v, t_s, n, a, n_v, a_v):
    """:func:`step_rounding` of every entry of :func:`step_matrix`, in its layout."""
    return _matrix(step_rounding, t_v, t_s, n, a, n_v, a_v)


def fixed_point(via, final, r):
    """Exact solution of iteration (9): ``S_v* = (theta_v - r S_f) / (1 - r)`` (needs r != 1)."""
    via, final, r = (np.asarray(x, dtype=float) for x in (via, final, r))
    with np.errstate(divide="ignore", invalid="ignore"):
        return (via - r * final) / (1.0 - r)


def zeta(start, stop, T, m, b):
    """The article's objective parameter of one term, eqs. (3) and (10).

    ``zeta = T - log_m(|stop - start| |m**T - m**b|)``, computed as
    ``-(ln|stop - start| + log(1 - m**(b - T))) / ln m``; ``+inf`` when ``stop == start``.
    """
    start, stop, T, m, b = (np.asarray(x, dtype=float) for x in (start, stop, T, m, b))
    L = np.log(m)
    with np.errstate(divide="ignore"):
        return -(np.log(np.abs(stop - start)) + _log1mexp((T - b) * L)) / L


def via_jumps(q0, S_v, t_v, n_v, a_v):
    """Jumps (right minus left limit) of velocity, acceleration and jerk at ``t_v``.

    The via term is held after ``t_v``, so the jumps are ``-V'(t_v-), -V''(t_v-), -V'''(t_v-)``.
    Returns an array of shape ``(3,) + broadcast shape``.
    """
    V = unit_step(t_v, t_v, n_v, a_v, order=3)[1:]
    return -(np.asarray(S_v, dtype=float) - np.asarray(q0, dtype=float)) * V


def time_scaled(Y, time_unit):
    """Profiles ``Y`` (order + 1, ...) of the model time ``tau = t / u`` as profiles of ``t``:
    ``d^k q / dt^k = (d^k q / dtau^k) / u**k`` (docs/model.md, "15. Time scale"); ``time_unit``
    ``u`` broadcasts against ``Y[0]``."""
    Y = np.asarray(Y, dtype=float)
    k = np.arange(Y.shape[0], dtype=float).reshape((-1,) + (1,) * (Y.ndim - 1))
    return Y / np.asarray(time_unit, dtype=float) ** k
