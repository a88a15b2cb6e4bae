"""The toppra problem behind every retiming in this package: toppra quieted and its subclasses
made lazily, the path made dimensionless, pieces solved with toppra and joined, retried.

toppra 0.6.10 (seidel solver, ``ParametrizeConstAccel`` output) finds the fastest path speed
sd(s) along a geometric path q(s). In 1-DOF its answer can be checked exactly against
:mod:`pipeline.baselines.optimum`; every 1-DOF result carries that exact value (``optimum``).
Plain toppra (Hermite path, sd = 0 at both ends, 1000 gridpoints) on 100 random via-point
homotopy paths (flat start, sharp end, velocity jump at t_v) returned ``FailUncontrollable`` 87
times, and 9 of its 13 answers were more than 0.1 % *below* the exact optimum (infeasible
motions). With the measures below: 99 ok, none below the optimum, median +0.20 %.

* **Units.** toppra's solver has absolute constants (variables within +-1e8, a 1-D line search
  cut at 1e10, zero tests at 1e-10). The problem is made dimensionless: s in [0, 1], q divided by
  its range, time in units of the exact optimum, so the path speed is O(1) in any units.
* **Flat stretches** (dq/ds and d2q/ds2 both ~ 0, like the homotopy start where every
  derivative vanishes): nothing bounds sd there; toppra lets sd^2 reach 1e16 and a stage LP
  leaves the solver's bounds: ``FailUncontrollable``, for some gridpoint counts and not others
  (all counts 100-2000 on Williams' polynomial as a Hermite path). Two fixes: sd^2 <= ``X_CAP``
  = 1e4 (sd <= 100 times its mean; 1e5 and 1e6 fail more often), and the end stretches that stay
  within ``TRIM_RTOL`` = 1e-6 of the range from the end position are cut off and moved exactly
  outside toppra (constant acceleration from rest; the joint enters toppra's part at the
  matching speed). Failures on the 100 paths: 87 (plain), 5 (cap; 36 needed a retry), 1
  (cap and trim; 4 retries).
* **Rest ends** (dq/ds = 0 at an end): the joint is at rest whatever sd is, so sd is left free
  there (the largest controllable value) instead of toppra's sd = 0. On the clamped spline
  30 -> 180 -> 120 (|v| <= 200, |a| <= 500, exact 1.884355 s) this cuts the error from +0.94 % to
  +0.047 % at 500 gridpoints (+4.5 % -> +0.23 % at 100). Not at a flat rest end (d2q/ds2 = 0 as
  well, Williams' polynomial): a free sd there let toppra brake inside the first segment at 2.4
  times the acceleration limit, so sd = 0 is kept there; and the free value is bounded by the
  velocity row of the next gridpoint (else |v| overshot 1.75 times inside the first segment).
* **Below the optimum.** Limits hold at gridpoints only; next to a rest end on a
  velocity-limited path sd^2 (linear per segment) overshoots the velocity limit inside segments
  by up to ~20 %. On 300 random clamped 3-waypoint splines at 200 gridpoints toppra was at most
  0.11 % below the optimum (and at most 0.50 % above); this shrinks like 1 / N^2.
* **Velocity jumps** (kinks: a via-point homotopy path that is not C1 at t_v): toppra enforces
  the limits at gridpoints only, so a kink between two gridpoints gave motions 1000-3900 times
  over the acceleration limit and 5-21 % *below* the exact optimum. Give the left and right
  limits of dq/ds as two samples with the same s: the path is split there and the pieces are
  joined exactly (same joint speed through a kink that keeps the direction, rest at one that
  reverses it). A motion whose sampled |v| or |a| exceeds ``LIMIT_FACTOR`` times the limit gets
  the status ``"LimitViolation"``.
* **Known limit.** toppra keeps the path acceleration constant per grid segment; where the joint
  is fast while dq/ds grows by orders of magnitude over a short stretch (the end term's flat
  start just after a via kink) it cannot follow and slows the joint down: 12 of the 100 paths
  over +1 %, at most +31 % (+39.5 % on a C0 path, +5 % on a C1 one, 5 of 200 random C1 rest
  paths ``inaccurate`` even after refinement). A larger cap, a pseudo-arc-length
  reparametrization, more gridpoints and a cap from the optimum's own sd did not help. 1-DOF
  retimings in this parameter are certified against the exact optimum (such a result is
  ``inaccurate (+x.x %)``, not a trusted duration); by default they are given the path in arc
  length instead, where dq/dsigma = 1 and the limit does not arise
  (:mod:`pipeline.baselines.toppra_path`). Multi-DOF paths keep it (their convergence estimate
  flags it).
* **Slivers.** Samples closer than ``SLIVER_RTOL`` (not a kink) are one sample
  (:func:`drop_slivers`).
* **Failures** are retried with other gridpoint counts (``RETRY_FACTORS``) and otherwise returned
  as a status; nothing is raised.
* **Cost.** seidel is the only solver wrapper installed here (qpOASES, ECOS, cvxpy are not;
  toppra disables ECOS). A solve is toppra's Python stage loop, ~20 us a gridpoint (two 1-D LPs
  back, one forward), plus ~0.7 ms a piece to build it, of which ``available_solvers()`` took
  0.3-0.4 ms: :func:`toppra_classes`'s TOPPRA builds the seidel wrapper directly, and the two
  constraint objects are built once per solve, not per piece.

``DEFAULT_GRIDPOINTS`` = 1000, uniform in s, for a single pass (time-uniform and Chebyshev
grids were not better; a grid from the exact optimum's sd*^2 is, see ``toppra_path``).
The error is first order, below ``ERROR_COEF / gridpoints`` = 3 / N on these paths
(not on the known-limit ones above): at 1000 gridpoints clamped spline +0.023 %,
Williams' polynomial under its own peaks +0.13 %, the article's via-point figures 2, 4, 6, 8, 9
+0.11 % to +0.26 %, about 19 ms a call here (100 gridpoints: +0.23 % to +2.6 %, 3-6 ms; 2000:
+0.012 % to +0.13 %, 35 ms).
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PPoly

__all__ = [
    "DEFAULT_GRIDPOINTS",
    "ERROR_COEF",
    "LIMIT_FACTOR",
    "PARALLEL_TOL",
    "REST_RTOL",
    "RETRY_FACTORS",
    "STRETCH_SEGMENTS",
    "TRIM_RTOL",
    "X_CAP",
    "SLIVER_RTOL",
    "drop_slivers",
    "path_samples",
    "resample_grid",
    "scaled_pieces",
    "solve_scaled",
    "toppra_classes",
    "trim_ends",
    "vector_norm",
]

DEFAULT_GRIDPOINTS = 1000
"""Default number of toppra gridpoints (uniform in the path parameter)."""

X_CAP = 1e4
"""Upper bound on the dimensionless squared path speed (sd <= 100 times its mean)."""

ERROR_COEF = 3.0
"""Measured bound on toppra's relative excess over the optimum: ``ERROR_COEF / gridpoints``."""

LIMIT_FACTOR = 2.0
"""A motion whose sampled |v| or |a| exceeds this times the limit is a ``LimitViolation``."""

RETRY_FACTORS = (1.0, 0.77, 1.31, 0.53)
"""Gridpoint counts tried in turn (times the requested count) until toppra succeeds."""

REST_RTOL = 1e-9
"""|dq/ds| <= REST_RTOL * max|dq/ds| counts as zero slope (rest end, stop at a kink)."""

TRIM_RTOL = 1e-6
"""End stretches within TRIM_RTOL * ptp(q) of the end position are moved outside toppra."""

STRETCH_SEGMENTS = 4
"""Multi-DOF trimmed end stretches are at most this many grid segments long."""

PARALLEL_TOL = 1e-6
"""Unit slope vectors (dimensionless) closer than this per joint count as one direction."""

SLIVER_RTOL = 1e-9
"""Samples closer than this times the range of s (and not a kink) are one sample."""

_MIN_PIECE_POINTS = 16


@contextlib.contextmanager
def _quiet_toppra():
    """Silence toppra's logger (a warning on every failure) for the duration of a call."""
    logger = logging.getLogger("toppra")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def _toppra():
    import toppra  # lazy: toppra imports matplotlib
    import toppra.algorithm
    import toppra.constraint

    return toppra


def _seidel():
    from toppra.solverwrapper import cy_seidel_solverwrapper  # lazy, as _toppra

    return cy_seidel_solverwrapper


def _make_classes():
    ta = _toppra()

    class PPolyPath(ta.interpolator.AbstractGeometricPath):
        """A toppra path from a vector-valued scipy PPoly (coefficients (k, m, dof))."""

        def __init__(self, pp: PPoly):
            self.pp = pp
            self._d = [pp, pp.derivative(1), pp.derivative(2)]

        def __call__(self, s, order=0):
            return np.asarray(self._d[order](np.asarray(s, dtype=float)))

        @property
        def dof(self):
            return self.pp.c.shape[2]

        @property
        def path_interval(self):
            return np.array([self.pp.x[0], self.pp.x[-1]], dtype=float)

        def get_duration(self):
            return float(self.pp.x[-1] - self.pp.x[0])

    class CappedVelocity(ta.constraint.JointVelocityConstraint):
        """Joint velocity limit plus sd^2 <= x_cap (keeps toppra's stage LPs bounded)."""

        def __init__(self, vlim, x_cap):
            super().__init__(vlim)
            self.x_cap = x_cap

        def compute_constraint_params(self, path, gridpoints):
            out = list(super().compute_constraint_params(path, gridpoints))
            xb = np.array(out[-1], dtype=float)
            xb[:, 1] = np.minimum(xb[:, 1], self.x_cap)
            out[-1] = xb
            return tuple(out)

    class TOPPRA(ta.algorithm.TOPPRA):
        """TOPPRA with the seidel solver, a terminal *range* of sd, and controllable sets
        computed once.

        ``__init__`` is the ``solver_wrapper="seidel"`` branch of toppra's
        ``ReachabilityAlgorithm.__init__`` without its ``available_solvers()``, which searches
        the import path for qpoases and cvxpy on every construction (0.3-0.4 ms a call here,
        more than toppra's stage loop on a 16-point grid). The solver is the same.
        """

        end_range = (0.0, 0.0)
        K = None

        def __init__(self, constraint_list, path, gridpoints, parametrizer):
            ta.algorithm.algorithm.ParameterizationAlgorithm.__init__(
                self, constraint_list, path, gridpoints=gridpoints, parametrizer=parametrizer)
            self.solver_wrapper = _seidel().seidelWrapper(self.constraints, self.path,
                                                          self.gridpoints, solve_lp1d=True)

        def compute_controllable_sets(self, sdmin, sdmax):
            if self.K is None:
                self.K = super().compute_controllable_sets(*self.end_range)
            return self.K

    return PPolyPath, CappedVelocity, TOPPRA


_CLASSES = None


def toppra_classes():
    global _CLASSES
    if _CLASSES is None:
        _CLASSES = _make_classes()
    return _CLASSES


# ----------------------------------------------------------------------------------------------
# solving (dimensionless: s in [0, 1], q~ = (q - q_ref) / Q, time in units of tau). Any number of
# joints: PPolys are vector-valued (coefficients (k, m, dof)), q_ref, Q, slopes, limits (dof,).
# ----------------------------------------------------------------------------------------------


def vector_norm(x):
    return float(np.sqrt(np.dot(x, x)))  # |x| exactly for one joint


@dataclass
class _Piece:
    pp: PPoly
    d_start: np.ndarray  # q~' at the start (right limit), (dof,)
    d_end: np.ndarray  # q~' at the end (left limit)
    x_free_start: float  # sd^2 allowed at a rest start (0: start at sd = 0)
    x_free_end: float
    n: int = 0
    algo: object = None
    ss: np.ndarray | None = None
    sd: np.ndarray | None = None


def _piece(pp, eps, a):
    """A piece with its end slopes and the sd^2 allowed at its ends if they are rest ends.

    At a rest end (dq/ds = 0 for every joint) any sd keeps the robot at rest and the largest
    controllable sd is optimal, provided an acceleration row bounds sd^2 there (|q''| X_CAP > a
    for some joint); at a flat end (q'' = 0 too) sd = 0 is kept (see the module docstring).
    """
    d0, d1 = np.asarray(pp(pp.x[0], 1), dtype=float), np.asarray(pp(pp.x[-1], 1), dtype=float)
    c0, c1 = np.abs(pp(pp.x[0], 2)), np.abs(pp(pp.x[-1], 2))
    free0 = bool(np.all(np.abs(d0) <= eps) and np.any(c0 * X_CAP > a))
    free1 = bool(np.all(np.abs(d1) <= eps) and np.any(c1 * X_CAP > a))
    return _Piece(pp, d0, d1, X_CAP if free0 else 0.0, X_CAP if free1 else 0.0)


def _passes(dl, dr, eps):
    """The robot can keep moving through a junction with slopes ``dl | dr`` (left | right).

    The joint velocities dq/ds * sd stay continuous with sd > 0 only if the two slopes point the
    same way (``dr`` a positive multiple of ``dl``, joints at rest on both sides or on neither).
    """
    ml, mr = np.abs(dl) > eps, np.abs(dr) > eps
    if not ml.any() or np.any(ml != mr) or np.any(np.sign(dl[ml]) != np.sign(dr[ml])):
        return False
    return bool(np.all(np.abs(dl / vector_norm(dl) - dr / vector_norm(dr)) <= PARALLEL_TOL))


class _Fail(Exception):
    pass


def resample_grid(grid, n):
    """``n`` points with the density of the sorted ``grid`` (its quantiles), ends kept."""
    out = np.interp(np.linspace(0.0, 1.0, int(n)), np.linspace(0.0, 1.0, grid.size), grid)
    out[0], out[-1] = grid[0], grid[-1]
    return out


def _piece_grid(x0, x1, n, grid):
    """Gridpoints of the piece [x0, x1]: ``n`` uniform ones, or those of the whole path's
    ``grid`` inside it (ends added; with ``_MIN_PIECE_POINTS`` uniform ones if fewer)."""
    inner = np.empty(0) if grid is None else grid[(grid > x0) & (grid < x1)]
    if grid is not None and inner.size + 2 >= _MIN_PIECE_POINTS:
        return np.concatenate([[x0], inner, [x1]])
    out = np.linspace(x0, x1, max(_MIN_PIECE_POINTS, n if grid is None else 0))
    out[0], out[-1] = x0, x1
    return np.union1d(out, inner) if inner.size else out


def _solve_pieces(pieces, v, a, n_total, eps, w_start, w_end, sd_start=None, sd_end=None,
                  grid=None, stops=False):
    """toppra on consecutive pieces, joined exactly at their junctions.

    ``v, a, eps``: per joint, (dof,). ``w_start``/``w_end``: the largest joint speed (dq~/dt~,
    1-DOF) allowed where the path begins/ends (after a trimmed end stretch), or None for a joint
    at rest there. ``sd_start``/``sd_end``: the same as the largest path speed (multi-DOF).
    ``grid``: gridpoints over the whole path (dimensionless s), else ``n_total`` uniform ones.
    ``stops``: the robot stops at every junction (else only where :func:`_passes` says so).
    The two constraint objects depend on the limits only and serve every piece.
    """
    PPolyPath, CappedVelocity, TOPPRA = toppra_classes()
    constraints = [CappedVelocity(np.stack([-v, v], axis=1), X_CAP),
                   _toppra().constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))]
    lengths = np.array([p.pp.x[-1] - p.pp.x[0] for p in pieces])
    for p, ln in zip(pieces, lengths, strict=True):
        grid_p = _piece_grid(p.pp.x[0], p.pp.x[-1], int(round(n_total * ln / lengths.sum())), grid)
        p.n = grid_p.size
        # a free rest end is bounded by the velocity row of its neighbouring gridpoint: toppra's
        # sd^2 is linear in s over a segment, and a larger end value overshoots |v| inside the
        # first segment (1.75 times v_max on velocity-limited splines, 0.17 % below the optimum)
        with np.errstate(divide="ignore"):
            p.x_free_start = min(p.x_free_start,
                                 float(np.min((v / np.abs(p.pp(grid_p[1], 1))) ** 2)))
            p.x_free_end = min(p.x_free_end,
                               float(np.min((v / np.abs(p.pp(grid_p[-2], 1))) ** 2)))
        p.algo = TOPPRA(constraints, PPolyPath(p.pp), grid_p, "ParametrizeConstAccel")

    def passes(k):  # the robot keeps moving through the junction k | k+1
        return not stops and _passes(pieces[k].d_end, pieces[k + 1].d_start, eps)

    last = len(pieces) - 1
    for k in range(last, -1, -1):  # backward: controllable sets
        p = pieces[k]
        if k == last and sd_end is not None:
            top = min(sd_end, np.sqrt(X_CAP))
        elif k == last and w_end is not None and np.all(np.abs(p.d_end) > eps):
            top = min(w_end / vector_norm(p.d_end), np.sqrt(X_CAP))
        elif k == last or not passes(k):
            top = np.sqrt(p.x_free_end)
        else:
            nxt = pieces[k + 1]
            w = vector_norm(nxt.d_start) * np.sqrt(nxt.algo.K[0, 1])  # fastest joint speed there
            top = min(w / vector_norm(p.d_end), np.sqrt(X_CAP))
        p.algo.end_range = (0.0, top)
        K = p.algo.compute_controllable_sets(0.0, top)
        if np.isnan(K).any():
            raise _Fail("FailUncontrollable")

    for k, p in enumerate(pieces):  # forward: greedy, the start speed from what came before
        x_top = max(float(p.algo.K[0, 1]), 0.0)
        if k == 0 and sd_start is not None:
            sd0 = min(sd_start, np.sqrt(x_top))
        elif k == 0 and w_start is not None and np.all(np.abs(p.d_start) > eps):
            sd0 = min(w_start / vector_norm(p.d_start), np.sqrt(x_top))
        elif k > 0 and passes(k - 1):
            prev = pieces[k - 1]
            sd0 = min(vector_norm(prev.d_end) * prev.sd[-1] / vector_norm(p.d_start), np.sqrt(x_top))
        else:
            sd0 = np.sqrt(min(x_top, p.x_free_start))
        p.algo.compute_parameterization(sd0, 0.0)
        data = p.algo.problem_data
        if data.return_code.name != "Ok":
            raise _Fail(data.return_code.name)
        p.ss = np.asarray(data.gridpoints, dtype=float)
        p.sd = np.maximum(np.asarray(data.sd_vec, dtype=float), 0.0)


def scaled_pieces(pieces_q, q_ref, scale_q):
    """Dimensionless vector-valued pieces: s on [0, 1], q~ = (q - q_ref) / scale_q per joint."""
    lo, hi = float(pieces_q[0].x[0]), float(pieces_q[-1].x[-1])
    span = hi - lo
    pps = []
    for pp in pieces_q:
        c = pp.c.copy() if pp.c.ndim == 3 else pp.c[..., None]
        c[-1] = c[-1] - q_ref
        k = c.shape[0] - 1
        c = c * (span ** (k - np.arange(k + 1)))[:, None, None] / scale_q
        pps.append(PPoly(c, (pp.x - lo) / span))
    return pps


def solve_scaled(pps, vt, at, n_req, w_start=None, w_end=None, sd_start=None, sd_end=None,
                 grid=None, stops=False):
    """toppra on the dimensionless pieces, retried with ``RETRY_FACTORS``.

    ``grid``: sorted gridpoints over [0, 1] (their density is kept on a retry), else ``n_req``
    uniform ones; ``stops``: rest at every junction. Returns ``(status, gridpoints used, solved
    pieces)``.
    """
    d_max = np.max([np.max(np.abs(pp(np.union1d(pp.x, np.linspace(pp.x[0], pp.x[-1], 1001)), 1)),
                           axis=0) for pp in pps], axis=0)
    eps = REST_RTOL * d_max  # per joint
    status, n_used, pieces = "FailUncontrollable", n_req, None
    for f in RETRY_FACTORS:
        pieces = [_piece(pp, eps, at) for pp in pps]
        try:
            with _quiet_toppra(), np.errstate(all="ignore"):
                n_f = max(_MIN_PIECE_POINTS, round(n_req * f))
                _solve_pieces(pieces, vt, at, n_f, eps, w_start, w_end, sd_start, sd_end,
                              None if grid is None else grid if f == 1.0
                              else resample_grid(grid, round(grid.size * f)), stops)
        except _Fail as e:
            status = str(e)
        except Exception as e:  # toppra raising is a status too
            status = f"error: {type(e).__name__}: {e}"
        else:
            status = "ok"
        n_used = sum(p.n for p in pieces)
        if status == "ok":
            break
    return status, n_used, pieces


def trim_ends(q, cuts, tol):
    """Sample range [i0, i1] left after cutting end stretches within ``tol`` of the end points.

    ``q`` (m,) or (dof, m) with ``tol`` per joint: a stretch ends where some joint leaves its
    tolerance. A stretch is cut only up to the first/last kink and so that >= 2 samples stay.
    """
    Q = np.atleast_2d(q)
    tol = np.reshape(tol, (-1, 1))
    n = Q.shape[1]
    moved = np.flatnonzero(np.any(np.abs(Q - Q[:, :1]) > tol, axis=0))
    i0 = int(moved[0]) - 1 if moved.size else 0
    if cuts.size:
        i0 = min(i0, int(cuts[0]) - 2)
    moved = np.flatnonzero(np.any(np.abs(Q - Q[:, -1:]) > tol, axis=0))
    i1 = int(moved[-1]) + 1 if moved.size else n - 1
    if cuts.size:
        i1 = max(i1, int(cuts[-1]) + 1)
    i0, i1 = max(i0, 0), min(i1, n - 1)
    if i1 - i0 < 1:
        return 0, n - 1
    return i0, i1


def drop_slivers(s, Q, dQ):
    """The samples without those closer than ``SLIVER_RTOL`` of the range to a neighbour (but not
    at the same s: a kink). A sliver is a Hermite segment whose curvature is rounding noise: a
    uniform time grid with a point one ulp after t_v (t_v / t_s = 0.6) gave q'' ~ 1e16 there,
    a stop in toppra's motion and +3.4 % over the exact optimum; with t_v = 1.8 (1 - 1e-16), t_s
    = 3 that sample even has the kink's s (three equal s). Of a close pair the sample that is
    not a kink's or an end's goes; of three or more equal s the first and the last stay (the
    left and right limits). ``s`` non-decreasing."""
    ds = np.diff(s)
    middle = np.flatnonzero((ds[:-1] == 0) & (ds[1:] == 0)) + 1  # a third sample at a kink's s
    if middle.size:
        keep = np.ones(s.size, bool)
        keep[middle] = False
        s, Q, dQ = s[keep], Q[:, keep], dQ[:, keep]
        ds = np.diff(s)
    close = np.flatnonzero((ds > 0) & (ds < SLIVER_RTOL * (s[-1] - s[0])))
    if close.size == 0:
        return s, Q, dQ
    kink = np.zeros(s.size, bool)
    kink[1:] |= ds == 0
    kink[:-1] |= ds == 0
    kink[[0, -1]] = True
    drop = np.where(kink[close + 1], close, close + 1)
    keep = np.ones(s.size, bool)
    keep[drop[~kink[drop]]] = False
    return s[keep], Q[:, keep], dQ[:, keep]


def path_samples(s, Q, dQ, name):
    """Checked path samples (s (m,), Q and dQ (dof, m)) without slivers (:func:`drop_slivers`)
    and the indices that start a new piece (after a kink): ``s, Q, dQ, cuts``.

    Raises ValueError (one line) on non-finite samples, decreasing s, a kink whose positions
    differ or a piece of fewer than 2 samples.
    """
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(dQ))):
        raise ValueError(f"s, {name}, d{name}_ds must be finite")
    ds = np.diff(s)
    if np.any(ds < 0) or not s[-1] > s[0]:
        raise ValueError("s must be non-decreasing with s[-1] > s[0]")
    s, Q, dQ = drop_slivers(s, Q, dQ)
    ds = np.diff(s)
    cuts = np.flatnonzero(ds == 0) + 1
    scale = np.ptp(Q, axis=1)[:, None]
    if np.any(np.abs(Q[:, cuts] - Q[:, cuts - 1]) > 1e-9 * scale):
        raise ValueError(f"a repeated s (kink) needs equal {name} on both samples")
    if np.any(np.diff(cuts) < 2) or (cuts.size and (cuts[0] < 2 or cuts[-1] > s.size - 2)):
        raise ValueError("each piece between kinks needs >= 2 samples")
    return s, Q, dQ, cuts
