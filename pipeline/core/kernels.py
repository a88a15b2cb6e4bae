"""Compiled kernels (numba) for trajectories that are sums of held unit steps,

    q(t) = q0 + sum_i c_i P(min(t, T_i); T_i, m_i, b_i)        (docs/model.md, §4 and §13),

one via point (:func:`pipeline.core.model.via_point_terms`) or ``k``
(:func:`pipeline.core.model.via_points_terms`, one interval between consecutive waypoints,
jumps at every via time): a term is held
after its time ``T_i`` (value ``c_i``, derivatives 0), and at a knot ``T_i`` that starts an
interval its derivatives are the right limits (0).

:func:`extrema` is the loop of :func:`pipeline.core.metrics.step_metrics`: per case, one pass over
each interval's samples (q, v, a, j of every term, in log space as
:func:`pipeline.core.model.unit_step`), the candidates of every extremum picked as
:func:`pipeline.core.metrics.trajectory_metrics` picks them, each refined by bracketed Newton on the
next two analytic derivatives (up to the step's 5th, for the jerk) where its samples resolve
it, else by the reference's golden section (:func:`_refine`).  The sample pass runs term by term
over the samples in SIMD lanes (:func:`_add_term`, its own branch-free exponential
:func:`_exp_parts`); point evaluations use the C library's.  Cost on Figure 8's family: ~0.4x
one numpy evaluation of 201 samples (``benchmarks/bench_metrics.py``).

This is the only module that imports numba (:mod:`pipeline.core.metrics` imports it on first use, so
``python -m pipeline --help`` stays without it).  The functions compile on their first call and
are cached on disk (``cache=True``: next to this file, or numba's user cache where that is not
writable): the first compile, once per installation and edit of this file, takes ~17 s
(:func:`extrema` ~12 s), a process that finds the cache loads them in ~1 s (numba's import
included).  :func:`warm_up` compiles or loads them: a runner's parent calls it before it forks
its workers, which then inherit the machine code.

:func:`solved_one_via` is the design search's other kernel: the closed form of one-via
candidates, the numpy path's operations in one loop (docs/model.md, "12. Automatic design").
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from .domain import MOVE_MIN, PASS_TOL, POLE_MARGIN, Q_MAX, RATE_ROUNDING, SINGULAR_RATE, T_MAX, T_MIN
from .model import _DEAD, log_step_norm

__all__ = ["TARGETS", "profile", "sampled", "extrema", "prepared", "step_profiles",
           "solved_one_via", "warm_up"]

#: The extrema per interval, (derivative, sign), sign 0 for the largest magnitude: those of
#: :func:`pipeline.core.metrics.trajectory_metrics`, in its order.
TARGETS = ((0, 1), (0, -1), (1, 0), (2, 0), (3, 0), (3, 1), (3, -1))
_KS = (0, 0, 1, 2, 3, 3, 3)
_SG = (1.0, -1.0, 0.0, 0.0, 0.0, 1.0, -1.0)
#: Newton stops after a step below this fraction of its bracket (two sample spacings); the next
#: iterate, exact to ~(1e-6)**2 of it, is evaluated and ends the refinement.
_STEP_TOL = 1e-6
_MAX_STEPS = 60

_LN2 = math.log(2.0)
_EPS = float(np.finfo(float).eps)

_jit = numba.njit(cache=True, error_model="numpy")
#: The per-sample functions, inlined into their callers (numba does not inline across functions
#: otherwise: twice the time a sample).
_inline = numba.njit(cache=True, error_model="numpy", inline="always")


@intrinsic
def _as_float(typingctx, x):
    """The float64 whose bits are the int64 ``x`` (a bit cast: vectorizes)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@intrinsic
def _as_int(typingctx, x):
    """The int64 whose bits are the float64 ``x``."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


if numba.config.DISABLE_JIT:  # pure Python (NUMBA_DISABLE_JIT=1, e.g. to debug): the same casts
    def _as_float(x):
        return np.int64(x).view(np.float64)

    def _as_int(x):
        return np.float64(x).view(np.int64)


_INV_LN2 = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts (Cody and Waite): k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_ROUND = 6755399441055744.0  # 1.5 * 2**52: x + _ROUND - _ROUND rounds x to an integer
#: ``expm1`` on ``|r| <= ln 2 / 2``: its Taylor coefficients ``1/k!``, k = 13 down to 2 (the
#: remainder below 2e-18 of ``|r|``).
_EXPM1 = tuple(1.0 / math.factorial(k) for k in range(13, 1, -1))


@_inline
def _exp_parts(x):
    """``exp(x) = (1 + p) s1 s2`` with ``p = expm1(r)`` of the remainder ``r = x - k ln 2``
    (``|r| <= ln 2 / 2``) and ``s1 s2 = 2**k`` as two normal powers of two (subnormal and zero
    results come out of the last product): ``exp`` and ``expm1`` of one argument from one
    polynomial, without a call or a branch, so that the sample loop vectorizes (AVX2: 4 lanes).
    Within ~1 ulp of libm's; NaN stays NaN."""
    x = -1100.0 if x < -1100.0 else (710.0 if x > 710.0 else x)
    y = x * _INV_LN2 + _ROUND
    k = y - _ROUND
    r = (x - k * _LN2_HI) - k * _LN2_LO
    c = _EXPM1
    p = ((((((((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) * r + c[6]) * r
               + c[7]) * r + c[8]) * r + c[9]) * r + c[10]) * r + c[11]
    p = r + r * r * p
    ki = _as_int(y) - _as_int(_ROUND)  # k as an integer (the low bits of y)
    h = ki >> 1
    return p, _as_float((h + 1023) << 52), _as_float((ki - h + 1023) << 52)


@_inline
def _exp(x):
    """``exp(x)`` by :func:`_exp_parts`."""
    p, s1, s2 = _exp_parts(x)
    return ((1.0 + p) * s1) * s2


@_inline
def _exp_expm1(x):
    """``exp(x)`` and ``expm1(x) = (2**k - 1) + 2**k p`` by :func:`_exp_parts` (to ~1 ulp near
    0, where k = 0, too; ``exp(x) - 1`` where 2**k overflows)."""
    p, s1, s2 = _exp_parts(x)
    s = s1 * s2
    e = ((1.0 + p) * s1) * s2
    return e, (e - 1.0 if x > 700.0 else (s - 1.0) + s * p)


@_inline
def _u(t, T, L, b):
    """``u = (g_T(t) - b) L`` exactly as unit_step computes it: near the pole (g - b small) P and
    w amplify its rounding by 1/(g - b), so a different rounding would move the profiles there."""
    return ((t - b) + (T - t) / t) * L


@_inline
def _value(t, inv, T, L, b, C):
    """``P`` and ``w = 1/(exp(u) - 1)`` of :func:`_step` by the C library's ``exp``/``expm1``
    (``-expm1(-u)`` below ``u = ln 2``): for the evaluations one at a time (Newton, golden
    section, jumps), where its table-driven exp beats the latency of :func:`_exp_parts`'
    polynomial (~3x)."""
    u = _u(t, T, L, b)
    if u < _LN2:
        em = -math.expm1(-u)
        e = 1.0 - em
    else:
        e = math.exp(-u)
        em = 1.0 - e
    r = 1.0 / em
    return math.exp((1.0 - T * inv) * L + C) * r, e * r


@_inline
def _value_lanes(t, inv, T, L, b, C):
    """:func:`_value` without a call or a branch, for the sample loop (:func:`_add_term`):
    ``exp(-u)`` and ``expm1(-u)`` from one :func:`_exp_parts` (within ~1 ulp of the C
    library's, so a sample can differ from :func:`_value` at the same time in the last bits)."""
    e, e1 = _exp_expm1(-_u(t, T, L, b))  # exp(-u), expm1(-u)
    r = -1.0 / e1
    return _exp((1.0 - T * inv) * L + C) * r, e * r


@_inline
def _logs(t, inv, T, L, P, w):
    """``P`` and the first three derivatives of ``h = log P`` of one unit step at ``t`` in
    ``(0, T]`` above the underflow threshold (``inv = 1/t``, computed once for all terms), from
    ``P`` and ``w`` (:func:`_value`), and the pieces the 4th and 5th derivatives reuse.

    The log-space form of :func:`pipeline.core.model.unit_step` (docs/model.md, "8. Numerics"), with
    ``P = exp((1 - T/t) L + C) / (1 - exp(-u))``: ``1 - exp(-u)`` serves both ``P`` and
    ``w = 1/(exp(u) - 1)``, two exponentials a sample."""
    LT = L * T
    i2 = inv * inv
    u1 = L * (1.0 - T * i2)
    u2 = 2.0 * LT * i2 * inv
    u3 = -3.0 * u2 * inv
    w2 = w * (1.0 + w)
    w3 = -w2 * (1.0 + 2.0 * w)
    h1 = LT * i2 - w * u1
    h2 = -u2 + w2 * u1 * u1 - w * u2
    h3 = -u3 + w3 * u1 * u1 * u1 + 3.0 * w2 * u1 * u2 - w * u3
    return P, h1, h2, h3, u1, u2, u3, w, w2, w3


@_inline
def _step(t, inv, T, L, b, C):
    """:func:`_logs` of the step at ``t`` (:func:`_value`)."""
    P, w = _value(t, inv, T, L, b, C)
    return _logs(t, inv, T, L, P, w)


@_inline
def _bell3(P, h1, h2, h3):
    """``P`` and its first three derivatives: ``P`` times the complete Bell polynomials of the
    derivatives of ``h``."""
    h1s = h1 * h1
    return P, P * h1, P * (h2 + h1s), P * (h3 + 3.0 * h1 * h2 + h1s * h1)


@_inline
def _step3(t, inv, T, L, b, C):
    """``P`` and its first three derivatives (:func:`_bell3`)."""
    P, h1, h2, h3, _, _, _, _, _, _ = _step(t, inv, T, L, b, C)
    return _bell3(P, h1, h2, h3)


@_inline
def _step3_lanes(t, inv, T, L, b, C):
    """:func:`_step3` by :func:`_value_lanes` (the sample loop)."""
    P, w = _value_lanes(t, inv, T, L, b, C)
    P, h1, h2, h3, _, _, _, _, _, _ = _logs(t, inv, T, L, P, w)
    return _bell3(P, h1, h2, h3)


@_inline
def _step4(t, inv, T, L, b, C):
    """``P`` and its first four derivatives: ``P`` times the complete Bell polynomials of the
    derivatives of ``h`` (``h''''`` as in :func:`_step5`)."""
    P, h1, h2, h3, u1, u2, u3, w, w2, w3 = _step(t, inv, T, L, b, C)
    u4 = -4.0 * u3 * inv
    w4 = w2 * (1.0 + 6.0 * w2)
    u1s = u1 * u1
    h4 = -u4 + w4 * u1s * u1s + 6.0 * w3 * u1s * u2 + w2 * (3.0 * u2 * u2 + 4.0 * u1 * u3) - w * u4
    h1s = h1 * h1
    return (P, P * h1, P * (h2 + h1s), P * (h3 + 3.0 * h1 * h2 + h1s * h1),
            P * (h4 + 4.0 * h1 * h3 + 3.0 * h2 * h2 + 6.0 * h1s * h2 + h1s * h1s))


@_inline
def _step5(t, inv, T, L, b, C):
    """``P`` and its first five derivatives (docs/model.md, "8. Numerics"): ``h''''`` and
    ``h'''''`` by Faa di Bruno on ``-log(1 - exp(-u))``, whose u-derivatives are ``-w, w2, w3``,
    ``w4 = w2 (1 + 6 w2)``, ``w5 = w3 (1 + 12 w2)``, with ``u'''' = 24 L T/t^5``,
    ``u''''' = -120 L T/t^6``."""
    P, h1, h2, h3, u1, u2, u3, w, w2, w3 = _step(t, inv, T, L, b, C)
    u4 = -4.0 * u3 * inv
    u5 = -5.0 * u4 * inv
    w4 = w2 * (1.0 + 6.0 * w2)
    w5 = w3 * (1.0 + 12.0 * w2)
    u1s = u1 * u1
    h4 = -u4 + w4 * u1s * u1s + 6.0 * w3 * u1s * u2 + w2 * (3.0 * u2 * u2 + 4.0 * u1 * u3) - w * u4
    h5 = (-u5 + w5 * u1s * u1s * u1 + 10.0 * w4 * u1s * u1 * u2
          + w3 * (15.0 * u1 * u2 * u2 + 10.0 * u1s * u3) + w2 * (10.0 * u2 * u3 + 5.0 * u1 * u4)
          - w * u5)
    h1s = h1 * h1
    return (P, P * h1, P * (h2 + h1s), P * (h3 + 3.0 * h1 * h2 + h1s * h1),
            P * (h4 + 4.0 * h1 * h3 + 3.0 * h2 * h2 + 6.0 * h1s * h2 + h1s * h1s),
            P * (h5 + 5.0 * h1 * h4 + 10.0 * h2 * h3 + 10.0 * h1s * h3 + 15.0 * h1 * h2 * h2
                 + 10.0 * h1s * h1 * h2 + h1s * h1s * h1))


@_inline
def _state(t, Ti, Li, knot):
    """0: the term is held (``t > T_i``, or its right limit at ``t = T_i = knot``); 1: it has
    underflowed to 0 with its derivatives (``t <= 0`` or ``t < 1e-4 T_i ln m_i``, as
    :func:`pipeline.core.model.unit_step`); 2: evaluate it."""
    if t > Ti or (t == Ti and Ti == knot):
        return 0
    if t <= 0.0 or t < _DEAD * Li * Ti:
        return 1
    return 2


@_inline
def _eval4(t, n, q0, c, T, L, b, C, knot):
    """``q, v, a, j`` and the 4th derivative of case ``n`` at ``t``; terms with ``T_i == knot``
    give their right limits at ``t = knot`` (a knot no term has, e.g. -1: left limits)."""
    q = v = a = j = d4 = 0.0
    inv = 1.0 / t
    for i in range(c.shape[1]):
        ci = c[n, i]
        if ci == 0.0:  # an empty term (point to point, S_v = q0): exactly nothing
            continue
        st = _state(t, T[n, i], L[n, i], knot)
        if st == 0:
            q += ci
        elif st == 2:
            P0, P1, P2, P3, P4 = _step4(t, inv, T[n, i], L[n, i], b[n, i], C[n, i])
            q += ci * P0
            v += ci * P1
            a += ci * P2
            j += ci * P3
            d4 += ci * P4
    return q + q0[n], v, a, j, d4


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _add_term(tt, inv, yq, yv, ya, yj, ci, T, L, b, C):
    """``c P`` of one term and its derivatives added at the samples ``tt`` (slices: a loop from
    0, which LLVM vectorizes, as it does not one from ``m0`` or inside :func:`_sample`'s).
    Multiply-adds fused (``contract``: one rounding instead of two, 5-10 % of the kernel)."""
    for m in range(tt.shape[0]):
        P0, P1, P2, P3 = _step3_lanes(tt[m], inv[m], T, L, b, C)
        yq[m] += ci * P0
        yv[m] += ci * P1
        ya[m] += ci * P2
        yj[m] += ci * P3


@_jit
def _sample(tt, M, n, q0, c, T, L, b, C, knot, Y, inv):
    """:func:`_eval4` without the 4th derivative at the samples ``tt[:M]`` into ``Y[:4, :M]``
    (the same sums, term by term; a jerk candidate gets its 4th derivative on demand): a term
    is held on a suffix of the samples and underflowed on a prefix, and the loop over the samples
    between has no call and no branch, so it vectorizes."""
    yq, yv, ya, yj = Y[0], Y[1], Y[2], Y[3]
    for m in range(M):
        inv[m] = 1.0 / tt[m]
        yq[m] = yv[m] = ya[m] = yj[m] = 0.0
    for i in range(c.shape[1]):
        ci = c[n, i]
        if ci == 0.0:
            continue
        Ti, Li, bi, Ci = T[n, i], L[n, i], b[n, i], C[n, i]
        m1 = M  # the held samples: m1 .. M - 1
        while m1 > 0 and _state(tt[m1 - 1], Ti, Li, knot) == 0:
            m1 -= 1
        m0 = 0  # the underflowed ones: 0 .. m0 - 1
        while m0 < m1 and _state(tt[m0], Ti, Li, knot) == 1:
            m0 += 1
        _add_term(tt[m0:m1], inv[m0:m1], yq[m0:m1], yv[m0:m1], ya[m0:m1], yj[m0:m1], ci, Ti,
                  Li, bi, Ci)
        for m in range(m1, M):
            yq[m] += ci
    for m in range(M):
        yq[m] += q0[n]


@_jit
def _point(t, n, q0, c, T, L, b, C, knot):
    """:func:`_eval4`, not inlined: for the evaluations outside the sample loop."""
    return _eval4(t, n, q0, c, T, L, b, C, knot)


@_jit
def _evaluate(t, n, q0, c, T, L, b, C, knot, acc, order):
    """:func:`_eval4` up to the derivative ``order`` (0 .. 5) into ``acc[:order + 1]``, the rest
    of ``acc[:6]`` NaN: the golden section of ``q`` needs ``P`` alone, Newton on ``y_k`` the
    derivatives to ``k + 2`` (each value the same as the full evaluation's)."""
    for k in range(6):
        acc[k] = 0.0 if k <= order else np.nan
    inv = 1.0 / t
    for i in range(c.shape[1]):
        ci = c[n, i]
        if ci == 0.0:
            continue
        st = _state(t, T[n, i], L[n, i], knot)
        if st == 0:
            acc[0] += ci
        elif st == 2 and order == 0:
            P0, _ = _value(t, inv, T[n, i], L[n, i], b[n, i], C[n, i])
            acc[0] += ci * P0
        elif st == 2 and order <= 3:
            P0, P1, P2, P3 = _step3(t, inv, T[n, i], L[n, i], b[n, i], C[n, i])
            acc[0] += ci * P0
            acc[1] += ci * P1
            acc[2] += ci * P2
            acc[3] += ci * P3
        elif st == 2 and order == 4:
            P0, P1, P2, P3, P4 = _step4(t, inv, T[n, i], L[n, i], b[n, i], C[n, i])
            acc[0] += ci * P0
            acc[1] += ci * P1
            acc[2] += ci * P2
            acc[3] += ci * P3
            acc[4] += ci * P4
        elif st == 2:
            P0, P1, P2, P3, P4, P5 = _step5(t, inv, T[n, i], L[n, i], b[n, i], C[n, i])
            acc[0] += ci * P0
            acc[1] += ci * P1
            acc[2] += ci * P2
            acc[3] += ci * P3
            acc[4] += ci * P4
            acc[5] += ci * P5
    acc[0] += q0[n]


@_inline
def _score(y, sign):
    """What is maximized: ``sign * y``, ``|y|`` for sign 0, -inf for NaN."""
    s = abs(y) if sign == 0.0 else sign * y
    return -np.inf if s != s else s


@_jit
def _vertex(tt, ys, m, M):
    """:func:`pipeline.core.metrics._vertex` at sample ``m``: the 3-point quadratic peak of a strict
    sampled local maximum (the sample itself at the ends), -inf elsewhere; and the vertex time
    (NaN where there is none)."""
    y1 = ys[m]
    if (m > 0 and y1 < ys[m - 1]) or (m < M - 1 and ys[m + 1] > y1):
        return -np.inf, np.nan
    if not ((m > 0 and y1 > ys[m - 1]) or (m < M - 1 and ys[m + 1] < y1)):
        return -np.inf, np.nan  # inside a plateau
    if m == 0 or m == M - 1:
        return y1, np.nan
    h1 = tt[m] - tt[m - 1]
    h2 = tt[m + 1] - tt[m]
    d1 = (y1 - ys[m - 1]) / h1
    d2 = (ys[m + 1] - y1) / h2
    a = (d2 - d1) / (h1 + h2)
    bq = d2 - a * h2
    top = y1 - bq * bq / (4.0 * a)
    if a < 0.0 and math.isfinite(top):
        return max(top, y1), tt[m] - bq / (2.0 * a)
    return y1, np.nan


@_jit
def _scores(q, v, a, j, s0, s1, s2, s3, s4, s5, s6):
    """The score (:func:`_score`) of every target of :data:`TARGETS` at every sample of the
    rows ``q, v, a, j`` into the rows ``s0 .. s6`` (slices of one length: a loop that
    vectorizes)."""
    for m in range(q.shape[0]):
        s0[m] = _score(q[m], 1.0)
        s1[m] = _score(q[m], -1.0)
        s2[m] = _score(v[m], 0.0)
        s3[m] = _score(a[m], 0.0)
        s4[m] = _score(j[m], 0.0)
        s5[m] = _score(j[m], 1.0)
        s6[m] = _score(j[m], -1.0)


@_jit
def _peak_bits(ym, y0, yp, flags, bit):
    """Set ``bit`` of ``flags[m]`` where ``y0[m]`` is a strict sampled local maximum between
    ``ym[m]`` and ``yp[m]`` (not below either, above one): the interior samples' test of
    :func:`_candidates`, over slices of one length, without a branch (a loop that vectorizes;
    int64 flags, as wide as the samples, so that no lane is packed)."""
    one = np.int64(1) << bit
    for m in range(y0.shape[0]):
        y, p, x = y0[m], ym[m], yp[m]
        flags[m] |= one * np.int64((y >= p) & (y >= x) & ((y > p) | (y > x)))


@_inline
def _rank(tt, ys, j, M, e, best):
    """Rank the strict sampled local maximum ``j`` of target ``e`` among the two with the highest
    :func:`_vertex` estimates so far, ``best[e] = (v1, i1, v2, i2, top)`` (an earlier one wins
    ties), and keep the largest score in ``top``."""
    best[e, 4] = max(best[e, 4], ys[j])
    est, _ = _vertex(tt, ys, j, M)
    if est > best[e, 0]:
        best[e, 2], best[e, 3] = best[e, 0], best[e, 1]
        best[e, 0], best[e, 1] = est, j
    elif est > best[e, 2]:
        best[e, 2], best[e, 3] = est, j


@_jit
def _candidates(tt, YS, M, want, flags, best):
    """Per target ``e`` of :data:`TARGETS` with ``want[e]``: the two strict sampled local maxima
    of its scores ``YS[e, :M]`` with the highest :func:`_vertex` estimates and the largest
    score, into ``best[e] = (v1, i1, v2, i2, top)`` (index 0 where there are fewer, as argmax
    does).  The interior samples are tested in SIMD lanes (:func:`_peak_bits`: a bit per
    target) and only the flagged ones visited, in order; the ends (one neighbour each) by
    themselves.  The largest score is at an end or a flagged sample (the first or last sample
    of a run of equal maxima is above its outer neighbour), so no other sample is read."""
    for e in range(7):
        best[e, 0], best[e, 1], best[e, 2], best[e, 3] = -np.inf, 0.0, -np.inf, 0.0
        best[e, 4] = max(YS[e, 0], YS[e, M - 1]) if M > 0 else -np.inf
    if M < 2:
        return
    for m in range(M):
        flags[m] = 0
    for e in range(7):
        if want[e]:
            _peak_bits(YS[e, 0:M - 2], YS[e, 1:M - 1], YS[e, 2:M], flags[1:M - 1], e)
    for e in range(7):  # the first sample: a maximum if above its one neighbour
        if want[e] and YS[e, 0] > YS[e, 1]:
            _rank(tt, YS[e], 0, M, e, best)
    for j in range(1, M - 1):
        f = flags[j]
        if f == 0:
            continue
        for e in range(7):
            if (f >> e) & 1:
                _rank(tt, YS[e], j, M, e, best)
    for e in range(7):  # the last sample
        if want[e] and YS[e, M - 1] > YS[e, M - 2]:
            _rank(tt, YS[e], M - 1, M, e, best)


@_jit
def _first(ys, y):
    """The first index of ``y`` in ``ys`` (the best sample, as argmax finds it)."""
    for j in range(ys.shape[0]):
        if ys[j] == y:
            return j
    return 0


@_inline
def _at(t, n, k, sign, knot, q0, c, T, L, b, C, acc):
    """The score of ``y_k`` at ``t``."""
    _evaluate(t, n, q0, c, T, L, b, C, knot, acc, k)
    return _score(acc[k], sign)


@_jit
def _golden(n, k, sign, a, b, iters, knot, q0, c, T, L, bs, C, acc):
    """The golden section of :func:`pipeline.core.metrics.trajectory_metrics` on ``[a, b]``, step
    for step (each point evaluated to derivative ``k`` only): the refinement where the samples
    do not resolve a peak.  Returns ``(t, score)``."""
    G = (math.sqrt(5.0) - 1.0) / 2.0
    x, y = b - G * (b - a), a + G * (b - a)
    fx = _at(x, n, k, sign, knot, q0, c, T, L, bs, C, acc)
    fy = _at(y, n, k, sign, knot, q0, c, T, L, bs, C, acc)
    for _ in range(iters):
        if fx >= fy:  # keep [a, y]
            b, y, fy = y, x, fx
            x = b - G * (b - a)
            fx = _at(x, n, k, sign, knot, q0, c, T, L, bs, C, acc)
        else:  # keep [x, b]
            a, x, fx = x, y, fy
            y = a + G * (b - a)
            fy = _at(y, n, k, sign, knot, q0, c, T, L, bs, C, acc)
    return (x, fx) if fx >= fy else (y, fy)


@_jit
def _resolved(tt, Y, k, s, i, j):
    """Do samples ``i, j`` resolve ``s * y_k`` between them: its change within a tenth of the
    trapezoid rule on the sampled ``s * y_(k+1)`` (exact for a parabola; a peak, dip or kink
    narrower than the spacing breaks it)?"""
    dy = s * (Y[k, j] - Y[k, i])
    trap = 0.5 * s * (Y[k + 1, i] + Y[k + 1, j]) * (tt[j] - tt[i])
    return abs(dy - trap) <= 0.1 * (abs(dy) + abs(trap))


@_jit
def _flat(n, sign, hi, best, q0, c, T, L, b, C):
    """Can no position in ``(0, hi]`` (so none of a bracket ending at ``hi``) score above
    ``best = sign * q0`` (case ``n``, ``sign`` +-1), whatever the rounding?  Where every
    term is before its time (``hi <= min(T_i, sqrt(T_i))``: none held, ``g_T`` decreasing),
    a term's step is at most its value's bound at ``hi``, ``exp(E(hi)) / (1 - exp(-u(hi)))``
    (``E`` increasing, ``u`` decreasing in ``t``).  If the terms that move the score up
    (``sign * c_i > 0``) stay below an eighth of ``q0``'s spacing together, every evaluation
    of ``q`` rounds to ``q0`` or moves it the other way: nothing between the samples beats
    ``best`` (docs/model.md, §10), and the golden section there would return ``best``."""
    if not (q0[n] != 0.0 and best == sign * q0[n]):
        return False
    _, e = math.frexp(abs(q0[n]))
    tol = math.ldexp(1.0, e - 56)  # an eighth of the spacing below |q0| (a power of 2: halved)
    up = 0.0
    for i in range(c.shape[1]):
        ci = c[n, i]
        if ci == 0.0:
            continue
        Ti = T[n, i]
        if hi > Ti or hi > math.sqrt(Ti):
            return False
        if sign * ci <= 0.0 or hi < _DEAD * L[n, i] * Ti:  # moves the score down, or is 0
            continue
        u = _u(hi, Ti, L[n, i], b[n, i])
        if not u > 0.0:
            return False
        up += abs(ci) * math.exp((1.0 - Ti / hi) * L[n, i] + C[n, i]) / -math.expm1(-u)
    return up * (1.0 + 1e-6) < tol


@_jit
def _signed_start(n, sign, hi, c, T, L, b, C):
    """Can no jerk in ``(0, hi]`` score above 0 (``sign * j <= 0``, ``sign`` +-1), whatever the
    rounding?  Every term is either underflowed there (``hi < 1e-4 T_i ln m_i``, or its
    exponent ``(1 - T_i/t) ln m_i + C_i``, increasing in ``t``, below -750 at ``hi``: its step
    is 0 and its derivatives 0 or NaN, which never scores above anything) or
    lowers the score (``sign * c_i < 0``) with a third derivative ``P3 >= 0``: before its time
    and ``sqrt(T_i)`` (not held, ``g_T`` decreasing, so ``u >= u(hi)``), with ``x = T_i ln m_i
    / t >= 16`` and ``u >= 16`` there.  Then ``P3 / (P A^3) >= 1 - 6/x - 4w > 0.6`` (``A = T
    ln m / t^2``, ``w = 1/(e^u - 1)``; docs/model.md, §10): every term's jerk has its
    coefficient's sign, and their sum cannot rise above 0.  The underflow edge of a rising
    motion's jerk minimum (of a falling one's maximum): a golden section there finds nothing."""
    for i in range(c.shape[1]):
        ci = c[n, i]
        if ci == 0.0:
            continue
        Ti, Li = T[n, i], L[n, i]
        if hi < _DEAD * Li * Ti or (1.0 - Ti / hi) * Li + C[n, i] < -750.0:
            continue  # 0 on (0, hi] (_state), or exp underflows to 0 there
        if not (sign * ci < 0.0 and hi <= Ti and hi <= math.sqrt(Ti) and Li * Ti >= 16.0 * hi
                and _u(hi, Ti, Li, b[n, i]) >= 16.0):
            return False
    return True


@_jit
def _refine(n, k, sign, i, tt, Y, ys, M, lo, hi, refine, q0, c, T, L, b, C, acc):
    """The local maximum of ``sign * y_k`` (``|y_k|`` for sign 0) next to sample ``i``, never
    below the sample's: ``(t, score)``, by :func:`_refine_signed`.  For ``|y_k|`` the signed
    refinement follows the sample's sign only: where ``y_k`` changes sign between sample ``i``
    and a neighbour, the other sign's lobe in the bracket can rise above both samples (a peak
    of ``|a|`` just before an end where ``a`` has turned over), so the golden section of
    :func:`pipeline.core.metrics.trajectory_metrics` on the bracket is taken as well."""
    best_t, best_y = _refine_signed(n, k, sign, i, tt, Y, ys, M, lo, hi, refine, q0, c, T, L, b,
                                    C, acc)
    ia, ib = max(i - 1, 0), min(i + 1, M - 1)
    lo_b, hi_b = max(tt[ia], lo), min(tt[ib], hi)
    y = Y[k, i]  # signs compared, not a product (which underflows to 0 for tiny values)
    turns = (y > 0.0 and (Y[k, ia] < 0.0 or Y[k, ib] < 0.0)) or \
        (y < 0.0 and (Y[k, ia] > 0.0 or Y[k, ib] > 0.0))
    if sign == 0.0 and hi_b > lo_b and turns:
        t, y = _golden(n, k, sign, lo_b, hi_b, refine, lo, q0, c, T, L, b, C, acc)
        if y > best_y:
            best_t, best_y = t, y
    return best_t, best_y


@_jit
def _refine_signed(n, k, sign, i, tt, Y, ys, M, lo, hi, refine, q0, c, T, L, b, C, acc):
    """The local maximum of ``sign * y_k`` (``|y_k|`` for sign 0) next to sample ``i``, never
    below the sample's: ``(t, score)``.

    Where the samples resolve the peak (:func:`_resolved`) and the sampled ``y_(k+1)`` changes
    sign from + to - between sample ``i`` and the neighbour it points to: Newton on
    ``y_(k+1) = 0`` with ``y_(k+2)``, started at the sampled vertex and kept inside the sign
    change (bisection where a step would leave it).  Where
    ``y_(k+1)`` has no such sign change although sample ``i`` is above that neighbour, or is far
    from linear over the bracket of both neighbours (its slope there against ``y_(k+2)`` at the
    root outside [1/3, 3]), or where the peak is off the samples' 3-point parabola by more than
    a tenth of its rise above the neighbours, the samples do not resolve it: then also the golden
    section of :func:`pipeline.core.metrics.trajectory_metrics` on that bracket, ``refine`` steps."""
    best_t, best_y = tt[i], ys[i]
    ia, ib = max(i - 1, 0), min(i + 1, M - 1)
    lo_b, hi_b = max(tt[ia], lo), min(tt[ib], hi)
    if not (hi_b > lo_b):
        return best_t, best_y
    if k == 0 and _flat(n, sign, hi_b, best_y, q0, c, T, L, b, C):
        return best_t, best_y  # the position still at q0 to rounding: nothing to refine
    if (k == 3 and sign != 0.0 and lo == 0.0 and best_y >= 0.0
            and _signed_start(n, sign, hi_b, c, T, L, b, C)):
        return best_t, best_y  # no jerk of the other sign yet: nothing scores above 0
    s = sign
    if s == 0.0:
        s = 1.0 if Y[k, i] > 0.0 else (-1.0 if Y[k, i] < 0.0 else 0.0)
    if k == 3:
        for j in (ia, i, ib):
            if Y[4, j] != Y[4, j]:
                Y[4, j] = _point(tt[j], n, q0, c, T, L, b, C, lo)[4]
    fa, fi, fb = s * Y[k + 1, ia], s * Y[k + 1, i], s * Y[k + 1, ib]
    if s == 0.0 or not (fi > 0.0 or fi < 0.0):  # a zero or stationary sample (or NaN)
        if ys[ia] == ys[i] == ys[ib] and fa == fi == fb == 0.0:
            return best_t, best_y  # flat (an underflowed start): nothing between the samples
        t, y = _golden(n, k, sign, lo_b, hi_b, refine, lo, q0, c, T, L, b, C, acc)
        return (t, y) if y > best_y else (best_t, best_y)
    if not (_resolved(tt, Y, k, s, ia, i) and _resolved(tt, Y, k, s, i, ib)):
        t, y = _golden(n, k, sign, lo_b, hi_b, refine, lo, q0, c, T, L, b, C, acc)
        return (t, y) if y > best_y else (best_t, best_y)
    if fi > 0.0:
        left, right, other, change = tt[i], hi_b, ib, fb < 0.0
    else:
        left, right, other, change = lo_b, tt[i], ia, fa > 0.0
    if not change:
        if ys[other] >= ys[i]:  # monotone towards that neighbour: its sample is the maximum
            return (tt[other], ys[other]) if ys[other] > best_y else (best_t, best_y)
        t, y = _golden(n, k, sign, lo_b, hi_b, refine, lo, q0, c, T, L, b, C, acc)
        return (t, y) if y > best_y else (best_t, best_y)
    width = hi_b - lo_b
    x = 0.5 * (left + right)
    if 0 < i < M - 1:
        _, xv = _vertex(tt, ys, i, M)
        if left < xv < right:
            x = xv
    done = False
    fpp = np.nan
    for _ in range(_MAX_STEPS):
        _evaluate(x, n, q0, c, T, L, b, C, lo, acc, k + 2)
        f = _score(acc[k], sign)
        if f > best_y:
            best_t, best_y = x, f
        fp = s * acc[k + 1]
        fpp = s * acc[k + 2]
        if done:
            break
        if fp > 0.0:
            left = x
        elif fp < 0.0:
            right = x
        else:
            break  # stationary (or NaN)
        xn = x - fp / fpp if fpp < 0.0 else np.nan
        if not (left < xn < right):
            xn = 0.5 * (left + right)
        if xn == x:
            break
        done = abs(xn - x) <= _STEP_TOL * width
        x = xn
    rho = (fa - fb) / (-fpp * (tt[ib] - tt[ia]))
    est, _ = _vertex(tt, ys, i, M) if 0 < i < M - 1 else (best_y, 0.0)
    depth = best_y - min(ys[ia], ys[ib])  # how far the peak rises above its neighbours
    if not (1.0 / 3.0 <= rho <= 3.0 and abs(best_y - est) <= 0.1 * depth):
        t, y = _golden(n, k, sign, lo_b, hi_b, refine, lo, q0, c, T, L, b, C, acc)
        if y > best_y:
            best_t, best_y = t, y
    return best_t, best_y


@_jit
def _grid(lo, hi, u, g, tt):
    """:func:`pipeline.core.metrics._grid`: ``lo + (hi - lo) u``, merged with ``hi g`` where lo = 0
    (both sorted) into ``tt``; returns the number of samples."""
    S = u.shape[0]
    if lo != 0.0 or g.shape[0] == 0:
        for j in range(S):
            tt[j] = lo + (hi - lo) * u[j]
        return S
    G = g.shape[0]
    iu = 0
    ig = 0
    for j in range(S + G):
        if ig >= G or (iu < S and lo + (hi - lo) * u[iu] <= hi * g[ig]):
            tt[j] = lo + (hi - lo) * u[iu]
            iu += 1
        else:
            tt[j] = hi * g[ig]
            ig += 1
    return S + G


@_jit
def profile(t, q0, c, T, L, b, C, knot, order):
    """Profiles of sums of held unit steps, ``(order + 1, N, M)`` at times ``t`` (N, M),
    ``order`` 3 or 5; ``knot`` (N,) where right limits are taken (-1: left limits)."""
    N, Mt = t.shape
    out = np.empty((order + 1, N, Mt))
    acc = np.empty(6)
    for n in range(N):
        for m in range(Mt):
            if order <= 3:
                acc[0], acc[1], acc[2], acc[3], _ = _point(t[n, m], n, q0, c, T, L, b, C,
                                                           knot[n])
            else:
                _evaluate(t[n, m], n, q0, c, T, L, b, C, knot[n], acc, 5)
            for k in range(order + 1):
                out[k, n, m] = acc[k]
    return out


def sampled(t, q0, c, T, L, b, C):
    """:func:`profile` to the jerk with left limits, by the sample loop of :func:`extrema`
    (:func:`_sample`: SIMD lanes, the exponentials of :func:`_exp_parts`, within a few ulps of
    :func:`profile`'s) on every row of ``t`` that is finite and sorted; the others point by
    point.  What a recording draws: ~4x faster than :func:`profile`.  ``(4, N, M)``, a view of
    a time-major ``(4, M, N)`` array: a recording batch's layout (rows of times, a column per
    case), taken without a transposing copy."""
    return _sampled(t, q0, c, T, L, b, C).transpose(0, 2, 1)


@_jit
def _sampled(t, q0, c, T, L, b, C):
    """:func:`sampled`, time-major: ``(4, M, N)``."""
    N, Mt = t.shape
    out = np.empty((4, Mt, N))
    Y = np.empty((5, Mt))
    inv = np.empty(Mt)
    tt = np.empty(Mt)
    for n in range(N):
        ok = True
        for m in range(Mt):
            tt[m] = t[n, m]
            if not (math.isfinite(tt[m]) and (m == 0 or tt[m] >= tt[m - 1])):
                ok = False
        if ok:
            _sample(tt, Mt, n, q0, c, T, L, b, C, -1.0, Y, inv)
            for k in range(4):
                for m in range(Mt):
                    out[k, m, n] = Y[k, m]
        else:
            for m in range(Mt):
                out[0, m, n], out[1, m, n], out[2, m, n], out[3, m, n], _ = _point(
                    t[n, m], n, q0, c, T, L, b, C, -1.0)
    return out


@_jit
def extrema(q0, c, T, L, b, C, knots, nint, u, g, rel, refine, want):
    """Extrema, jumps and velocity sign changes of ``N`` sums of held unit steps.

    ``q0`` (N,), ``c, T, L = ln m, b, C = ln(1 - m**(b - T))`` (N, K) are the terms;
    ``knots`` (N, I + 1) the interval ends ``0 = k_0 < k_1 < ...``, of which case ``n`` uses the
    first ``nint[n] + 1``.  Interval ``s`` is sampled at ``lo + (hi - lo) u`` (and ``hi g`` where
    it starts at 0), with right limits at ``lo``.  Returns ``(t_ext, y_ext, jumps, ends,
    signs)``: per interval and target of :data:`TARGETS`, the time and score (``sign * y`` or
    ``|y|``) of the extremum (N, I, 7; NaN for unused intervals); the jumps (right minus left)
    of v, a, j at every interior knot ``k_1 .. k_(I-1)`` (N, max(I - 1, 1), 3; NaN where a case
    has fewer intervals); v and a at the end (N, 2); the velocity
    sign changes over all samples, ignoring ``|v| <= rel * max |v|`` (N,).  ``want`` (7,
    bool): the targets refined (the others NaN; ``|v|``, which the sign changes need, always).
    """
    N = q0.shape[0]
    I = knots.shape[1] - 1
    Mmax = u.shape[0] + g.shape[0]
    t_ext = np.full((N, I, 7), np.nan)
    y_ext = np.full((N, I, 7), np.nan)
    jumps = np.full((N, max(I - 1, 1), 3), np.nan)
    ends = np.empty((N, 2))
    signs = np.zeros(N, dtype=np.int64)
    tt = np.empty(Mmax)
    Y = np.empty((5, Mmax))
    inv = np.empty(Mmax)
    YS = np.empty((7, Mmax))
    vel = np.empty(I * Mmax)
    acc = np.empty(6)
    flags = np.zeros(Mmax, dtype=np.int64)
    best = np.empty((7, 5))
    wanted = want.copy()
    wanted[2] = True  # |v|: the sign changes need it
    for n in range(N):
        nv = 0
        for s in range(nint[n]):
            lo, hi = knots[n, s], knots[n, s + 1]
            M = _grid(lo, hi, u, g, tt)
            _sample(tt, M, n, q0, c, T, L, b, C, lo, Y, inv)
            for m in range(M):
                Y[4, m] = np.nan  # the 4th derivative: computed where a jerk candidate needs it
                vel[nv] = Y[1, m]
                nv += 1
            _scores(Y[0, :M], Y[1, :M], Y[2, :M], Y[3, :M], YS[0, :M], YS[1, :M], YS[2, :M],
                    YS[3, :M], YS[4, :M], YS[5, :M], YS[6, :M])
            _candidates(tt, YS, M, wanted, flags, best)
            for e in range(7):
                if not wanted[e]:
                    continue
                k, sign = _KS[e], _SG[e]
                ys = YS[e]
                i1, i2 = int(best[e, 1]), int(best[e, 3])
                bt, by = _refine(n, k, sign, i1, tt, Y, ys, M, lo, hi, refine, q0, c, T, L, b,
                                 C, acc)
                t2, y2 = _refine(n, k, sign, i2, tt, Y, ys, M, lo, hi, refine, q0, c, T, L, b,
                                 C, acc)
                if y2 > by or by != by:  # the first candidate wins ties, as argmax
                    bt, by = t2, y2
                if not (by >= best[e, 4]):  # never below the best sample
                    top = _first(ys[:M], best[e, 4])
                    bt, by = tt[top], ys[top]
                t_ext[n, s, e] = bt
                y_ext[n, s, e] = by
        v_peak = np.nan  # the largest |v| of the intervals (NaN ignored, as np.fmax)
        for s in range(nint[n]):
            if v_peak != v_peak or y_ext[n, s, 2] > v_peak:
                v_peak = y_ext[n, s, 2]
        last = 0.0
        count = 0
        for j in range(nv):
            vj = vel[j]
            sj = 0.0 if abs(vj) <= rel * v_peak else (np.sign(vj) if vj == vj else np.nan)
            if sj != 0.0 and last != 0.0 and sj != last:
                count += 1
            if sj != 0.0:
                last = sj
        signs[n] = count
        for s in range(1, nint[n]):  # every interior knot: a via time
            ks = knots[n, s]
            right = _point(ks, n, q0, c, T, L, b, C, ks)
            left = _point(ks, n, q0, c, T, L, b, C, -1.0)
            jumps[n, s - 1, 0] = right[1] - left[1]
            jumps[n, s - 1, 1] = right[2] - left[2]
            jumps[n, s - 1, 2] = right[3] - left[3]
        _, ends[n, 0], ends[n, 1], _, _ = _point(knots[n, nint[n]], n, q0, c, T, L, b, C, -1.0)
    return t_ext, y_ext, jumps, ends, signs


@_inline
def _log1mexp(u):
    """``log(1 - exp(-u))`` as :func:`pipeline.core.model._log1mexp` computes it (the same calls in
    the same order: the same bits where numpy's are the C library's; numpy's AVX-512 code may
    differ in the last bit)."""
    return math.log(-math.expm1(-u)) if u < _LN2 else math.log1p(-math.exp(-u))


@_inline
def _shape_ok(b, T):
    """:func:`pipeline.core.domain._shape_ok`: ``b`` the domain's margin below the pole bound of ``T``."""
    bound = 2.0 * math.sqrt(T) - 1.0 if T >= 1.0 else T
    return b <= bound - POLE_MARGIN * max(1.0, T)


@_inline
def _in_domain(q0, via, final, t_v, t_s, n, a, n_v, a_v):
    """:func:`pipeline.core.domain.in_domain` of one case with one via point and no time unit."""
    for x in (q0, via, final, t_v, t_s, n, a, n_v, a_v):
        if not math.isfinite(x):
            return False
    W = max(abs(q0), abs(final))
    if not (T_MIN <= t_s <= T_MAX and n > 1.0 and _shape_ok(a, t_s) and W <= Q_MAX):
        return False
    if not (T_MIN <= t_v <= T_MAX and t_v < t_s and n_v > 1.0 and _shape_ok(a_v, t_v)
            and abs(via) <= Q_MAX):
        return False
    W = max(W, abs(via))
    d1, d2 = abs(via - q0), abs(final - via)
    return (d1 == 0.0 or d1 >= MOVE_MIN * W) and (d2 == 0.0 or d2 >= MOVE_MIN * W)


@_inline
def _step_rounding(t, T, L, b, C):
    """:func:`pipeline.core.model.step_rounding` of ``0 < t < T`` above the dead zone (``C`` its
    ``log_step_norm``): the same terms in the same order."""
    u = ((t - b) + (T - t) / t) * L
    w = math.exp(-u) / -math.expm1(-u)
    bound = _EPS * (L * T / t + 2.0 * abs(C) + 2.0 * abs(_log1mexp(u))
                    + w * L * (abs(t - b) + (T - t) / t + abs(T - b)))
    return bound if math.isfinite(bound) else math.inf


@_jit
def solved_one_via(q0, via, final, t_v, t_s, n, a, n_v, a_v):
    """The closed-form solutions of ``K`` one-via-point cases without a time unit (arrays
    ``(K,)`` each; model times), the operations of :func:`pipeline.core.solvers.solve_batch`, and
    their terms as :func:`prepared` gives them: the design search's candidates in one compiled
    pass.  The same domain test and statuses; ``S_v`` and the terms the same bits where numpy's
    exp and log are the C library's, else within a few ulps (``r``) and the ulps ``S_v``'s
    condition ``|S_v - S_f| / |1 - r|`` makes of them (tests/core/test_kernels.py, ``COND_EPS``).

    ``ok[i]``: case ``i`` is in the domain (:func:`pipeline.core.domain.in_domain`) and its status is
    ``"exact"``: ``r = P(t_v; t_s, n, a)`` (:func:`pipeline.core.model.unit_step`), ``S_v = (theta_v -
    r S_f) / (1 - r)`` (``S_f`` where ``theta_v = S_f``; none where ``|1 - r| <= 8 eps``), and the
    waypoints passed within :func:`pipeline.core.solvers.pass_tolerance` (the via point's miss plus
    ``(4 eps + step_rounding r) |S_v - S_f|``, as :func:`pipeline.core.solvers._misses`); a NaN via
    point (point to point there) is not ``ok``.  Returns ``(ok, S_v, q0, c, T, L, b, C)``; the
    rows that are not ``ok`` hold NaN or leftovers."""
    K = q0.size
    ok = np.zeros(K, dtype=np.bool_)
    S = np.full(K, np.nan)
    c, T, L, b, C = (np.full((K, 2), np.nan), np.full((K, 2), np.nan), np.full((K, 2), np.nan),
                     np.full((K, 2), np.nan), np.full((K, 2), np.nan))
    for i in range(K):
        if not _in_domain(q0[i], via[i], final[i], t_v[i], t_s[i], n[i], a[i], n_v[i], a_v[i]):
            continue
        Ts, Le, tv = t_s[i], math.log(n[i]), t_v[i]
        Ce = _log1mexp((Ts - a[i]) * Le)
        if tv <= 0.0 or tv < _DEAD * Le * Ts:
            r, rounding = 0.0, 0.0
        else:
            h = (1.0 - Ts / tv) * Le + Ce - _log1mexp(((tv - a[i]) + (Ts - tv) / tv) * Le)
            r = math.exp(h)
            rounding = _step_rounding(tv, Ts, Le, a[i], Ce)
        if via[i] == final[i]:
            s = final[i]
        elif abs(1.0 - r) <= SINGULAR_RATE:
            continue  # r = 1 and via != final: infeasible
        else:
            s = (via[i] - r * final[i]) / (1.0 - r)
        tol = PASS_TOL * max(max(abs(q0[i]), abs(final[i])), abs(via[i]))
        up, down = s - q0[i], final[i] - s
        m0 = abs((up * 0.0 + down * 0.0) + q0[i] - q0[i])
        m1 = (abs((up * 1.0 + down * r) + q0[i] - via[i])
              + (RATE_ROUNDING + rounding * abs(r)) * abs(s - final[i]))
        m2 = abs((up * 1.0 + down * 1.0) + q0[i] - final[i])
        if not (m0 <= tol and m1 <= tol and m2 <= tol):  # NaN fails too
            continue  # inaccurate
        ok[i] = True
        S[i] = s
        Lv = math.log(n_v[i])
        c[i, 0], c[i, 1] = up, down
        T[i, 0], T[i, 1] = tv, Ts
        L[i, 0], L[i, 1] = Lv, Le
        b[i, 0], b[i, 1] = a_v[i], a[i]
        C[i, 0], C[i, 1] = _log1mexp((tv - a_v[i]) * Lv), Ce
    return ok, S, q0.copy(), c, T, L, b, C


def prepared(terms) -> tuple:
    """``(q0, c, T, L, b, C)`` of :func:`extrema` and :func:`profile` from ``terms = (q0, c, T,
    m, b)`` (:func:`pipeline.core.model.via_point_terms`): contiguous float64, ``L = ln m`` and
    ``C = ln(1 - m**(b - T))``."""
    # writable C copies: one compiled signature whatever the caller's arrays (a read-only
    # view would compile another, seconds in every worker)
    q0, c, T, m, b = (np.array(x, dtype=float, order="C") for x in terms)
    with np.errstate(invalid="ignore", divide="ignore"):  # harmless parameters of empty terms
        return q0, c, T, np.log(m), b, log_step_norm(T, m, b)


def step_profiles(terms, t, order: int = 3) -> np.ndarray:
    """Profiles ``(order + 1, N, M)`` of sums of held unit steps at times ``t`` (N, M), left
    limits at every term's time: :meth:`pipeline.BatchSolution.profiles` compiled, equal to
    ~1e-14 relative (what a recording draws; ``order`` 3 by :func:`sampled`, ~30x faster than
    numpy, 5 by :func:`profile`)."""
    q0, c, T, L, b, C = prepared(terms)
    # a writable C copy: one compiled signature whatever the caller's layout (a read-only or
    # broadcast view would compile another, seconds in every worker)
    t = np.array(np.broadcast_to(np.asarray(t, float), (q0.size, np.shape(t)[-1])), order="C")
    if order == 3:
        return sampled(t, q0, c, T, L, b, C)
    return profile(t, q0, c, T, L, b, C, np.full(q0.size, -1.0), int(order))


#: The kernels whose compilation :func:`warm_up` triggers (each cached on disk by numba).
_COMPILED = ("extrema", "sampled", "profile", "solved_one_via")
_announced = False


def cached() -> bool:
    """Whether numba's on-disk cache holds every kernel for this source file (its index is
    stamped with the file's mtime and size), so that a first call loads instead of compiling.
    Read through numba's cache object (not public API): where that fails, True (say nothing)."""
    try:
        return all(globals()[name]._cache._cache_file._load_index() for name in _COMPILED)
    except Exception:  # another numba's internals, NUMBA_DISABLE_JIT: unknown
        return True


def announce(stream=None) -> None:
    """One line, once per process, where the first use will compile (~17 s on 2 cores) rather
    than load: a user should not take the silence for a hang."""
    global _announced
    if _announced or cached():
        return
    _announced = True
    print("compiling the kernels once (~15 s; numba caches them for later runs)",
          file=stream or sys.stderr, flush=True)


def warm_up() -> None:
    """Compile :func:`extrema`, :func:`sampled`, :func:`profile` and :func:`solved_one_via` (or
    load them from the on-disk cache) for the types the metrics, the recordings and the design
    search pass, so that forked workers inherit them."""
    solved_one_via(*np.ones((9, 1)))
    one = np.ones((1, 2))
    extrema(np.zeros(1), one, 2.0 * one, one, np.zeros((1, 2)), np.zeros((1, 2)),
            np.array([[0.0, 1.0, 2.0]]), np.array([2], dtype=np.int64), np.linspace(0.0, 1.0, 3),
            np.array([0.5, 1.0]), 1e-9, 40, np.ones(7, dtype=np.bool_))
    for order in (3, 5):
        step_profiles((np.zeros(1), one, 2.0 * one, 2.0 * one, np.zeros((1, 2))),
                      np.array([[0.5, 1.0]]), order)


if getattr(sys.stderr, "isatty", lambda: False)():  # a library user at a terminal
    announce()
