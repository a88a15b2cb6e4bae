"""The least possible peak of |v|, |a| or |j| through waypoints at fixed times, certified.

For one 1-DOF case (times ``0 = t_0 < .. < t_(k+1) = t_s``, positions ``p_0 .. p_(k+1)``,
starting at rest) the least peak of the ``order``-th derivative ``u`` over motions through the
waypoints at those times is a linear program in ``u`` (docs/model.md, "Fixed-time bounds"):

    min ||u||_inf  s.t.  <g_r, u> = b_r,   g_r(s) = (c_r - s)_+^d_r / d_r!

one row per waypoint ``i >= 1`` (``c = t_i``, ``d = order - 1``, ``b = p_i - p_0``) and per end
condition at ``t_s`` (``v = 0``: ``d = order - 2``; ``a = 0``: ``d = order - 3``; ``b = 0``).
Its dual: any ``y`` with ``b^T y = 1`` gives the lower bound ``1 / int |h_y|``,
``h_y = sum_r y_r g_r`` piecewise polynomial of degree ``order - 1`` between waypoint times,
integrated exactly (its real roots per piece).  Every answer is a certificate: a feasible motion
(its peak the upper bound), a dual point (the lower bound) and their relative gap.

Order 1 is closed form (the mean value theorem).  Orders 2, 3: the fast path is Newton on the
dual's ``m = k + 1..k + 3`` unknowns (exact gradient ``int sign(h) g_r``, Hessian from h's roots)
and the bang-bang motion ``u = U sign(h)`` recovered by Newton on ``U`` and the switch times; where
it does not certify (singular segments, where h vanishes and ``u`` takes interior values), the LP
on a grid of piecewise-constant ``u`` (HiGHS, tightened tolerances), refined near h's roots,
then the fast path again from the grid's dual.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ENDS", "GAP", "Motion", "LeastPeak", "least_peak", "constraint_rows", "dual_bound",
           "grid_lp"]

#: End conditions at t_s: none, v = 0, v = a = 0 (order 2: only v matters, a may jump).
ENDS = ("free", "v", "va")
#: The relative gap upper / lower - 1 a trusted value meets.
GAP = 1e-3
_ROUNDS = 8  # grid refinements at most
#: The active sets tried after Newton from the least-squares start (segments where |h| is
#: below these fractions of its peak held singular): order 2 often has singular segments,
#: order 3 less often (at k = 4 one case in ten: (1e-3,) certifies 81 -> 86 % there).
_FIRST = {2: (1e-3, 2e-1, 5e-1), 3: (1e-3,)}
#: Order 2: every _WATCH Newton iterations, the segments whose relative peak of |h| is below
#: _EARLY and has halved since are held singular at once (Newton creeps towards h = 0 there).
_WATCH = 6
_EARLY = 0.3


@dataclass(frozen=True)
class Motion:
    """A motion whose ``order``-th derivative is ``u[c]`` on ``[knots[c], knots[c+1]]``,
    starting at rest at ``q0``; integrated exactly."""

    order: int
    knots: np.ndarray
    u: np.ndarray
    q0: float
    _states: np.ndarray = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        n, L = self.order, np.diff(self.knots)
        s = np.zeros((len(self.u) + 1, n))  # q, v, a up to order - 1 at each knot
        s[0, 0] = self.q0
        for c in range(len(self.u)):
            s[c + 1] = _taylor(s[c], self.u[c], L[c], n)
        object.__setattr__(self, "_states", s)

    def coefficients(self) -> np.ndarray:
        """``q`` on each cell as ``sum_p c[cell, p] x^p`` in ``x = t - knots[cell]``: (cells, 6)."""
        n = self.order
        c = np.zeros((len(self.u), 6))
        for d in range(n):
            c[:, d] = self._states[:-1, d] / math.factorial(d)
        c[:, n] = self.u / math.factorial(n)
        return c

    @property
    def peak(self) -> float:
        return float(np.max(np.abs(self.u))) if self.u.size else 0.0

    def profile(self, t) -> np.ndarray:
        """Position, velocity, acceleration, jerk at ``t``: ``(4, M)`` (right limits at knots)."""
        t = np.atleast_1d(np.asarray(t, float))
        c = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.u) - 1)
        dt = t - self.knots[c]
        out = np.zeros((4, t.size))
        n = self.order
        for d in range(n + 1):  # derivative d from the state at the knot and u
            acc = self.u[c] * dt ** (n - d) / math.factorial(n - d)
            for e in range(d, n):
                acc = acc + self._states[c, e] * dt ** (e - d) / math.factorial(e - d)
            out[d] = acc
        return out


def _taylor(state, u, L, n):
    out = np.empty(n)
    for d in range(n):
        out[d] = u * L ** (n - d) / math.factorial(n - d) + sum(
            state[e] * L ** (e - d) / math.factorial(e - d) for e in range(d, n))
    return out


@dataclass(frozen=True)
class LeastPeak:
    """A certified least peak: ``bound`` (the dual's lower bound; nan unless trusted),
    ``upper`` (the motion's peak), ``gap = upper / lower - 1``, ``status`` (``"ok"``: the fast
    path certified it, ``"refined"``: the grid fallback did, ``"inaccurate (+x.x %)"``, or
    ``"n/a: ..."`` for bad input), the ``motion`` and the dual point ``y`` (b^T y = 1)."""

    bound: float
    upper: float
    gap: float
    status: str
    motion: Motion | None = None
    y: np.ndarray | None = None
    lower: float = np.nan
    solve_time: float = np.nan

    @property
    def ok(self) -> bool:
        return self.status in ("ok", "refined")


def constraint_rows(times, positions, order: int, end: str):
    """``(c, d, b)``: anchor times, degrees and right-hand sides of the LP's rows."""
    t, p = np.asarray(times, float), np.asarray(positions, float)
    c = list(t[1:])
    d = [order - 1] * (len(t) - 1)
    b = list(p[1:] - p[0])
    if order >= 2 and end in ("v", "va"):
        c.append(t[-1]), d.append(order - 2), b.append(0.0)
    if order == 3 and end == "va":
        c.append(t[-1]), d.append(0), b.append(0.0)
    return np.array(c), np.array(d), np.array(b)


# --- h = sum y_r g_r, piecewise polynomial in x = s - t_j on each segment [t_j, t_(j+1)] ---

def _segment_coefficients(tt, c, d):
    """``C[r, j, p]``: g_r on segment j as ``sum_p C x^p`` (degree <= 2)."""
    S = len(tt) - 1
    C = np.zeros((len(c), S, 3))
    delta = c[:, None] - tt[None, :-1]                       # (m, S)
    on = c[:, None] > tt[None, :-1] + 1e-15 * (1 + abs(tt[-1]))
    for r in range(len(c)):
        dl = delta[r]
        if d[r] == 0:
            C[r, :, 0] = 1.0
        elif d[r] == 1:
            C[r, :, 0], C[r, :, 1] = dl, -1.0
        else:
            C[r, :, 0], C[r, :, 1], C[r, :, 2] = dl * dl / 2, -dl, 0.5
        C[r] *= on[r][:, None]
    return C


def _pieces(hc, L):
    """Sub-intervals of each segment between h's real roots: ``(xa, xb)`` of shape (S, 3)."""
    a2, a1, a0 = hc[:, 2], hc[:, 1], hc[:, 0]
    with np.errstate(all="ignore"):  # no real roots: nan; a2 = 0: q / a2 infinite, a0 / q linear
        q = -0.5 * (a1 + np.copysign(np.sqrt(a1 * a1 - 4 * a2 * a0), a1))
        r = np.stack([q / a2, a0 / q], axis=1)            # the stable quadratic roots
        r = np.where((r > 0) & (r < L[:, None]), r, L[:, None])
    r.sort(axis=1)
    x = np.concatenate([np.zeros((len(L), 1)), r, L[:, None]], axis=1)
    return x[:, :-1], x[:, 1:]


def _poly(hc, x):
    """Polynomials ``hc`` (..., 3) at ``x``; ``x`` of shape (S, K) against ``hc`` (S, 3)."""
    x = np.asarray(x, float)
    if x.ndim == 2:
        hc = hc[:, None, :]
    return hc[..., 0] + x * (hc[..., 1] + x * hc[..., 2])


@dataclass
class _Problem:
    """The scaled LP: times in [0, 1], positions by their largest offset."""

    tt: np.ndarray
    c: np.ndarray
    d: np.ndarray
    b: np.ndarray
    C: np.ndarray
    L: np.ndarray

    @classmethod
    def make(cls, tt, c, d, b):
        return cls(tt, c, d, b, _segment_coefficients(tt, c, d), np.diff(tt))

    def __post_init__(self):
        S = len(self.L)
        #: ``Cp[r, p * S + j]``: the coefficients by power, then segment (one product gives h).
        self.Cp = np.ascontiguousarray(self.C.transpose(0, 2, 1).reshape(len(self.c), -1))
        self._seg2 = np.tile(np.arange(S), 2)
        self._L2 = np.tile(self.L, 2)
        self._zero = np.zeros(S)
        self.linear = not np.any(self.C[..., 2])  # order 2: h piecewise linear
        self._d1 = self.d[:, None] + 1
        self._fact0 = np.array([math.factorial(int(k)) for k in self.d], float)[:, None]
        self._fact1 = self._fact0 * self._d1

    def dual(self, y, hessian=False):
        """``f = int |h_y|``, its gradient ``int sign(h) g_r`` (and Hessian from the roots):
        on each segment the pieces between h's real roots (the stable quadratic formula),
        closed-form signed antiderivatives on each."""
        if self.linear:
            return self._dual_linear(y, hessian)
        L = self.L
        h0, h1, h2 = (y @ self.Cp).reshape(3, -1)
        with np.errstate(all="ignore"):  # no real roots: nan; h2 = 0: q / h2 infinite
            q = -0.5 * (h1 + np.copysign(np.sqrt(h1 * h1 - 4 * h2 * h0), h1))
            r1, r2 = q / h2, h0 / q
        r1 = np.where((r1 > 0) & (r1 < L), r1, L)
        r2 = np.where((r2 > 0) & (r2 < L), r2, L)
        lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
        X = np.array([self._zero, lo, hi, L])                    # (4, S) the pieces' ends
        mid = 0.5 * (X[:-1] + X[1:])
        sg = np.sign(h0 + mid * (h1 + mid * h2))                 # (3, S) h's sign per piece
        X2 = X * X
        P = np.array([X, X2 / 2, X2 * X / 3])                   # antiderivatives of x^p
        W = np.sum((P[:, 1:] - P[:, :-1]) * sg, axis=1)          # (3, S) signed monomials
        f = float(h0 @ W[0] + h1 @ W[1] + h2 @ W[2])
        g = self.Cp @ W.ravel()
        if not hessian:
            return f, g
        R = np.concatenate([lo, hi])
        inner = R < self._L2                                     # the interior roots
        x, j = R[inner], self._seg2[inner]
        dh = np.maximum(np.abs(h1[j] + 2 * h2[j] * x), 1e-12)
        C = self.C[:, j, :]                                      # (m, R, 3)
        gv = C[..., 0] + x * (C[..., 1] + x * C[..., 2])
        return f, g, 2 * (gv / dh) @ gv.T

    def _dual_linear(self, y, hessian):
        """:meth:`dual` where h is piecewise linear (order 2): one root a segment, the same
        pieces and sums with the quadratic terms (all zero) left out."""
        L, S = self.L, len(self.L)
        h0, h1 = (y @ self.Cp[:, :2 * S]).reshape(2, -1)
        with np.errstate(all="ignore"):  # h1 = 0: no root (inf or nan)
            r = -h0 / h1
        lo = np.where((r > 0) & (r < L), r, L)
        X = np.array([self._zero, lo, L])
        mid = 0.5 * (X[:-1] + X[1:])
        sg = np.sign(h0 + mid * h1)
        P = np.array([X, X * X / 2])
        W = np.sum((P[:, 1:] - P[:, :-1]) * sg, axis=1)
        f = float(h0 @ W[0] + h1 @ W[1])
        g = self.Cp[:, :2 * S] @ W.ravel()
        if not hessian:
            return f, g
        j = np.flatnonzero(lo < L)
        x = lo[j]
        C = self.C[:, j, :]
        gv = C[..., 0] + x * C[..., 1]
        return f, g, 2 * (gv / np.maximum(np.abs(h1[j]), 1e-12)) @ gv.T

    def cells(self, y, singular=()):
        """The motion's cells from h_y's sign pattern: ``edges`` (cells + 1), ``sign`` per cell
        (0: free, on a singular segment, split in ``2 * order`` sub-cells) and which edges move
        (a switch between opposite signs)."""
        hc = np.einsum("r,rjp->jp", y, self.C)
        xa, xb = _pieces(hc, self.L)
        mid = _poly(hc, 0.5 * (xa + xb))
        edges, sg, moving = [0.0], [], [False]
        nsub = 16
        for j in range(len(self.L)):
            if j in singular:
                for e in np.linspace(self.tt[j], self.tt[j + 1], nsub + 1)[1:]:
                    sg.append(0.0), edges.append(e), moving.append(False)
                continue
            for a, b_, m in zip(xa[j], xb[j], mid[j], strict=True):
                if b_ - a <= 1e-13:
                    continue
                s = float(np.sign(m))
                if sg and s == sg[-1] and s != 0:
                    edges[-1] = self.tt[j] + b_
                else:
                    if sg:
                        moving[-1] = s != 0 and sg[-1] != 0
                    sg.append(s), edges.append(self.tt[j] + b_), moving.append(False)
        return np.array(edges), np.array(sg), np.array(moving)

    def segment_peaks(self, y):
        """max |h_y| on each segment relative to the largest (singular segments: ~0)."""
        hc = np.einsum("r,rjp->jp", y, self.C)
        x = np.linspace(0.0, 1.0, 9)[None, :] * self.L[:, None]
        peak = np.max(np.abs(_poly(hc, x)), axis=1)
        return peak / (np.max(peak) + 1e-300)

    def cell_integrals(self, edges):
        """``A[r, c] = int_cell g_r``: exact, (m, cells)."""
        z = np.maximum(self.c[:, None] - edges[None, :], 0.0) ** self._d1 / self._fact1
        return z[:, :-1] - z[:, 1:]

    def g_at(self, s):
        return np.maximum(self.c[:, None] - s[None, :], 0.0) ** self.d[:, None] / self._fact0 \
            * (self.c[:, None] > s[None, :])


def dual_bound(prob: _Problem, y) -> float:
    """The lower bound ``b^T y / int |h_y|`` of any dual point (scaled units)."""
    f, _ = prob.dual(np.asarray(y, float))
    by = float(prob.b @ y)
    return by / f if f > 0 and by > 0 else 0.0


def _null_basis(A):
    """An orthonormal basis of ``A z = 0``."""
    _, sv, Vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-12 * (sv[0] if sv.size else 1.0)))
    return Vt[rank:].T


def _dual_newton(prob: _Problem, y, singular=(), iterations=40, watch=None):
    """Newton on ``min int |h_y|`` over ``b^T y = 1`` (and ``h_y = 0`` on the ``singular``
    segments: an active set), from ``y``; returns the best ``y`` (None: no such y).
    ``watch(y)``, if given, sees every ``_WATCH``-th iterate: True stops (it certified).
    Levenberg-Marquardt in the reduced Hessian's eigenbasis: one decomposition per accepted
    step, one evaluation per trial."""
    b = prob.b
    K = [prob.C[:, j, :int(prob.d.max()) + 1].T for j in singular]
    A = np.vstack([b[None, :], *K])
    rhs = np.zeros(len(A))
    rhs[0] = 1.0
    y0 = np.linalg.lstsq(A, rhs, rcond=None)[0]
    if np.max(np.abs(A @ y0 - rhs)) > 1e-9:
        return None
    Z = _null_basis(A)
    y = y0 + Z @ (Z.T @ (np.asarray(y, float) / float(b @ y) - y0)) if float(b @ y) > 0 else y0
    if Z.shape[1] == 0:
        return y
    f, g, H = prob.dual(y, hessian=True)
    lam = 1e-10  # the damping (relative to the mean curvature): a failed step raises it
    for it in range(iterations):
        if watch is not None and it and it % _WATCH == 0 and watch(y):
            return y
        gz = Z.T @ g
        e, V = np.linalg.eigh(Z.T @ H @ Z)
        e = np.maximum(e, 0.0)
        scale = float(e.sum()) / len(e) + 1e-300
        gv = V.T @ gz
        for _ in range(10):
            with np.errstate(all="ignore"):  # no curvature at all: inf, then the gradient
                step = -V @ (gv / (e + lam * scale))
                slope = -float(gz @ step)
            if not (math.isfinite(slope) and slope > 0):  # a step not finite: nor its slope
                step, slope = -gz / scale, float(gz @ gz) / scale
            with np.errstate(all="ignore"):  # a step beyond float range: a failed trial below
                point = y + Z @ step
            if not np.all(np.isfinite(point)):
                lam = min(lam * 1e6, 1e30)
                continue
            trial = prob.dual(point, hessian=True)  # its gradient, Hessian if taken
            if trial[0] <= f - 1e-4 * slope:
                lam = max(lam / 10, 1e-12)
                break
            # a step far too long (f grows with it): shrink it by as much at once
            lam = min(lam * (30.0 if trial[0] < 30 * f else min(trial[0] / f, 1e6)), 1e30)
        else:
            break
        y = point
        done = f - trial[0] <= 1e-7 * f  # enough: the primal's Newton refines the switches
        f, g, H = trial
        if done:
            break
    return y


def _primal(prob: _Problem, y, singular=(), iterations=30):
    """The motion ``u = U sign(h_y)``, free on the ``singular`` segments: Newton on U, the
    switch times and the free values so that ``G u = b`` exactly (min-norm steps). Returns
    ``(edges, u)`` or None (no consistent motion of h's pattern within |u| <= U)."""
    edges, sg, moving = prob.cells(y, singular)
    if len(sg) == 0 or np.any((sg == 0) & ~np.isin(_segment_of(prob, edges), list(singular))):
        return None
    free = sg == 0
    A = prob.cell_integrals(edges)
    sol = np.linalg.lstsq(np.column_stack([A @ sg, A[:, free]]), prob.b, rcond=None)[0]
    U, w = float(sol[0]), sol[1:]
    bn = np.max(np.abs(prob.b))
    mv = np.flatnonzero(moving)
    last = np.inf
    for it in range(iterations + 1):
        if np.any(np.diff(edges) < 0):
            return None
        u = U * sg
        u[free] = w
        A = prob.cell_integrals(edges)
        F = A @ u - prob.b
        res = np.max(np.abs(F))
        if res <= 1e-13 * bn or it == iterations or (it >= 4 and res > 0.5 * last):
            break
        last = res
        J = np.column_stack([A @ sg, A[:, free],
                             prob.g_at(edges[mv]) * (u[mv - 1] - u[mv])[None, :]])
        step = np.linalg.lstsq(J, -F, rcond=None)[0]
        U += step[0]
        w = w + step[1:1 + free.sum()]
        edges = edges.copy()
        edges[mv] += step[1 + free.sum():]
    if np.max(np.abs(F)) > 1e-10 * bn:
        return None
    if w.size and np.max(np.abs(w)) > abs(U):  # free values within |U| (an active set)
        u[free] = _within(A[:, free], prob.b - A[:, ~free] @ u[~free], abs(U), w)
    return edges, u


def _within(A, r, U, w, rounds=8):
    """Values with ``A w = r`` (exactly, as ``w``) and ``|w| <= U`` (to 1e-9) where this finds
    them: an active set on the box, the values beyond ``U`` held at ``+-U`` and the others the
    least-norm fit of what remains, a few solves (A is rank-deficient: the g_r span degree
    < order on a segment). Else the last feasible values (beyond U: no certificate; on 254
    attempts of the benchmark's cases, alternating projections never found one either)."""
    tol = 1e-10 * (np.max(np.abs(r)) + U * np.max(np.abs(A)))
    held = np.zeros(len(w), bool)
    for _ in range(rounds):  # each round holds more values
        beyond = np.abs(w) > U * (1 + 1e-9)
        if not beyond.any():
            break
        held |= beyond
        if held.all():
            break
        v = np.where(held, np.sign(w) * U, w)
        rest = r - A[:, held] @ v[held]
        x = np.linalg.lstsq(A[:, ~held], rest, rcond=1e-10)[0]
        if np.max(np.abs(A[:, ~held] @ x - rest)) > tol:
            break
        v[~held] = x
        w = v
    return w


def _segment_of(prob, edges):
    """The segment of each cell (by its midpoint)."""
    mid = 0.5 * (edges[:-1] + edges[1:])
    return np.clip(np.searchsorted(prob.tt, mid) - 1, 0, len(prob.L) - 1)


def _fast(prob: _Problem, y, consider, thresholds=(1e-3, 1e-2, 5e-2, 2e-1, 5e-1)) -> bool:
    """Dual Newton from ``y`` and the primal of its pattern; then with the segments where h is
    small held singular (an active set): first where the start's h vanishes (a grid LP's dual
    shows them exactly), then where Newton's is below a few ``thresholds``. True once a
    certificate closes."""
    seen = set()

    def singular_certifies(s, y):
        singular = tuple(int(j) for j in s)
        if not singular or singular in seen or len(singular) == len(prob.L):
            return False
        seen.add(singular)
        ys = _dual_newton(prob, y, singular)
        if ys is None:
            return False
        cand = _primal(prob, ys, singular)
        return cand is not None and consider(*cand, ys)

    start = prob.segment_peaks(y)
    certified, last = [False], [start]

    def watch(y):
        """Newton creeps (linearly) towards h = 0 on the segments of a singular optimum:
        those whose peak keeps shrinking are held there at once."""
        rel = prob.segment_peaks(y)
        shrinking = (rel < _EARLY) & (rel < 0.5 * last[0])
        last[0] = rel
        certified[0] = singular_certifies(np.flatnonzero(shrinking), y)
        return certified[0]

    y = _dual_newton(prob, y, watch=watch if prob.d.max() == 1 else None)
    if certified[0]:
        return True
    bang = _primal(prob, y)
    if bang is not None and consider(*bang, y):
        return True
    rel = prob.segment_peaks(y)
    sets = [np.flatnonzero(start < 1e-6)] + [np.flatnonzero(rel < t) for t in thresholds]
    return any(singular_certifies(s, y) for s in sets)


def grid_lp(prob: _Problem, edges):
    """The LP on a grid of piecewise-constant u (HiGHS, tightened tolerances): ``(u, y)``,
    ``u`` projected onto ``G u = b`` exactly, ``y`` the equality rows' duals; None on failure."""
    from scipy.optimize import linprog  # scipy's import (~0.3 s) only when the fallback runs

    A = prob.cell_integrals(edges)
    m, N = A.shape
    cost = np.zeros(N + 1)
    cost[-1] = 1.0
    eye = np.eye(N)
    A_ub = np.block([[eye, -np.ones((N, 1))], [-eye, -np.ones((N, 1))]])
    for method in ("highs", "highs-ipm"):  # the interior point where the simplex stops on
        # numerical difficulties (status 4: seen by the tests' reference LP, 1500 cells, order 3)
        res = linprog(cost, A_ub=A_ub, b_ub=np.zeros(2 * N),
                      A_eq=np.hstack([A, np.zeros((m, 1))]), b_eq=prob.b,
                      bounds=[(None, None)] * N + [(0, None)], method=method,
                      options={"primal_feasibility_tolerance": 1e-10,
                               "dual_feasibility_tolerance": 1e-10})
        if res.status != 4:
            break
    if res.status != 0:
        return None
    u = res.x[:N]
    u = u + A.T @ np.linalg.lstsq(A @ A.T, prob.b - A @ u, rcond=None)[0]
    return u, np.asarray(res.eqlin.marginals, float)


def _refine(prob: _Problem, edges, *ys):
    """The grid with every cell holding a root of h_y (or next to one) split in 8, for each
    ``y`` given: the best certificate's and the last LP's (their roots can differ, and a grid
    refined around the first alone can leave the LP's dual where it was: a gap of 0.24 % stayed
    for 8 rounds at times 0..5, positions 46.5625, 46.5625, 0, 0, 30.6875, 0)."""
    hit = np.zeros(len(edges) - 1, bool)
    for y in ys:
        sw, _, _ = prob.cells(y)
        idx = np.clip(np.searchsorted(edges, sw[1:-1]) - 1, 0, len(hit) - 1)
        for di in (-1, 0, 1):
            hit[np.clip(idx + di, 0, len(hit) - 1)] = True
    new = [edges[:1]]
    for c in range(len(hit)):
        new.append(np.linspace(edges[c], edges[c + 1], 9)[1:] if hit[c] else edges[c + 1: c + 2])
    return np.concatenate(new)


def _initial_dual(prob: _Problem):
    """The least-squares dual ``M^-1 b`` (M the Gram matrix of the g_r): a start for Newton."""
    S = len(prob.L)
    P = np.arange(3)
    Lp = prob.L[:, None, None] ** (P[:, None] + P[None, :] + 1) / (P[:, None] + P[None, :] + 1)
    M = np.einsum("rjp,sjq,jpq->rs", prob.C, prob.C, Lp) + 0 * S
    return np.linalg.lstsq(M, prob.b, rcond=None)[0]


def _certificate(prob, edges, u, y):
    lower = dual_bound(prob, y)
    upper = float(np.max(np.abs(u)))
    return lower, upper, (upper / lower - 1 if lower > 0 else np.inf)


def _problem_message(t, p, order, end):
    if order not in (1, 2, 3):
        return f"order = {order!r}: allowed 1 (velocity), 2 (acceleration), 3 (jerk)"
    if end not in ENDS:
        return f"end = {end!r}: allowed {', '.join(ENDS)}"
    if t.ndim != 1 or p.shape != t.shape or t.size < 2:
        return f"times and positions: {t.size} and {p.size} values; need the same number, >= 2"
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        return "times and positions must be finite (a NaN or inf was given)"
    if t[0] != 0 or np.any(np.diff(t) <= 0):
        return f"times = {np.round(t, 6).tolist()}: must start at 0 and increase strictly"
    return ""


def least_peak(times, positions, order: int, end: str = "free") -> LeastPeak:
    """The certified least peak of ``|d^order q / dt^order|`` through ``positions`` at
    ``times`` (``times[0] = 0``), at rest at t = 0, with the ``end`` condition at the last time.
    Never raises: bad input is an ``"n/a: ..."`` status."""
    start = time.perf_counter()
    t, p = np.asarray(times, float), np.asarray(positions, float)
    msg = _problem_message(t, p, order, end)
    if msg:
        return LeastPeak(np.nan, np.nan, np.nan, f"n/a: {msg}")
    if order == 1:
        slopes = np.diff(p) / np.diff(t)
        peak = float(np.max(np.abs(slopes)))
        return LeastPeak(peak, peak, 0.0, "ok", Motion(1, t, slopes, float(p[0])), lower=peak,
                         solve_time=time.perf_counter() - start)
    T = float(t[-1])
    c, d, b = constraint_rows(t / T, p, order, end)
    B = float(np.max(np.abs(b)))
    if B == 0:  # at rest throughout
        return LeastPeak(0.0, 0.0, 0.0, "ok", Motion(order, t[[0, -1]], np.zeros(1), float(p[0])),
                         lower=0.0, solve_time=time.perf_counter() - start)
    prob = _Problem.make(t / T, c, d, b / B)
    scale = B / T ** order
    best = None  # (gap, lower, upper, edges, u, y)

    def consider(edges, u, y):
        nonlocal best
        lower, upper, gap = _certificate(prob, edges, u, y)
        if best is None or gap < best[0]:
            best = (gap, lower, upper, edges, u, y)
        return best[0] <= GAP

    status = "ok"
    if not _fast(prob, _initial_dual(prob), consider, _FIRST[order]):
        status = "refined"
        edges = np.unique(np.concatenate([np.linspace(a, b_, 17) for a, b_ in
                                          zip(prob.tt[:-1], prob.tt[1:], strict=True)]))
        for _ in range(_ROUNDS):
            lp = grid_lp(prob, edges)
            if lp is None:
                break
            u, yl = lp
            if float(prob.b @ yl) <= 0:
                break
            if consider(edges, u, yl):
                break
            if _fast(prob, yl, consider):
                break
            edges = _refine(prob, edges, best[5], yl)
    elapsed = time.perf_counter() - start
    if best is None:
        return LeastPeak(np.nan, np.nan, np.nan, "error: no feasible motion found",
                         solve_time=elapsed)
    gap, lower, upper, edges, u, y = best
    motion = Motion(order, edges * T, u * scale, float(p[0]))
    if gap > GAP:
        status = f"inaccurate (+{100 * gap:.1f} %)"
    return LeastPeak(lower * scale if gap <= GAP else np.nan, upper * scale, gap, status, motion,
                     y, lower * scale, elapsed)
