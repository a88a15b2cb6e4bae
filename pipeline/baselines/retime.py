"""Time-optimal retiming of a 1-DOF path with toppra (|v| <= v_max, |a| <= a_max).

toppra 0.6.10 (seidel solver, ``ParametrizeConstAccel`` output) finds the fastest path speed
sd(s) along a geometric path q(s). In 1-DOF its answer can be checked exactly against
:mod:`pipeline.baselines.optimum`; every result carries that exact value (``optimum``).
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
  over +1 %, at most +31 %. A larger cap and a pseudo-arc-length reparametrization did not help.
  Compare ``duration`` with ``optimum``.
* **Failures** are retried with other gridpoint counts (``RETRY_FACTORS``) and otherwise returned
  as a status; nothing is raised.

**Several joints** (:func:`retime_joint_path`): the same measures per joint (each joint divided by
its range, time in units of :func:`joint_lower_bound`); the trimmed end stretches are one
constant-path-acceleration segment along the exact path, at most ``STRETCH_SEGMENTS`` grid
segments long (see the function). On 7-DOF straight lines (quintic blend, Panda limits):
+0.31 % to +0.40 % over the exact optimum at 1000 gridpoints, |a| at most 0.04 % over its limit.

Default ``DEFAULT_GRIDPOINTS`` = 1000, uniform in s (time-uniform and Chebyshev grids were not
better). The error is first order, below ``ERROR_COEF / gridpoints`` = 3 / N on these paths
(not on the known-limit ones above): at 1000 gridpoints clamped spline +0.023 %,
Williams' polynomial under its own peaks +0.13 %, the article's via-point figures 2, 4, 6, 8, 9
+0.11 % to +0.26 %, about 19 ms a call here (100 gridpoints: +0.23 % to +2.6 %, 3-6 ms; 2000:
+0.012 % to +0.13 %, 35 ms).
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly

from .optimum import breakpoints, optimal_duration, path_optimal_duration

__all__ = [
    "DEFAULT_GRIDPOINTS",
    "ERROR_COEF",
    "LIMIT_FACTOR",
    "STRETCH_SEGMENTS",
    "TRIM_RTOL",
    "X_CAP",
    "JointRetimeResult",
    "RetimeResult",
    "joint_lower_bound",
    "retime_joint_path",
    "retime_path",
    "retime_waypoints",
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

_MIN_PIECE_POINTS = 16
_SAMPLES_PER_SEGMENT = 8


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
        """TOPPRA with a terminal *range* of sd, and controllable sets computed once."""

        end_range = (0.0, 0.0)
        K = None

        def compute_controllable_sets(self, sdmin, sdmax):
            if self.K is None:
                self.K = super().compute_controllable_sets(*self.end_range)
            return self.K

    return PPolyPath, CappedVelocity, TOPPRA


_CLASSES = None


def _classes():
    global _CLASSES
    if _CLASSES is None:
        _CLASSES = _make_classes()
    return _CLASSES


# ----------------------------------------------------------------------------------------------
# solving (dimensionless: s in [0, 1], q~ = (q - q_ref) / Q, time in units of tau). Any number of
# joints: PPolys are vector-valued (coefficients (k, m, dof)), q_ref, Q, slopes, limits (dof,).
# ----------------------------------------------------------------------------------------------


def _norm(x):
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
    return bool(np.all(np.abs(dl / _norm(dl) - dr / _norm(dr)) <= PARALLEL_TOL))


class _Fail(Exception):
    pass


def _solve_pieces(pieces, v, a, n_total, eps, w_start, w_end, sd_start=None, sd_end=None):
    """toppra on consecutive pieces, joined exactly at their junctions.

    ``v, a, eps``: per joint, (dof,). ``w_start``/``w_end``: the largest joint speed (dq~/dt~,
    1-DOF) allowed where the path begins/ends (after a trimmed end stretch), or None for a joint
    at rest there. ``sd_start``/``sd_end``: the same as the largest path speed (multi-DOF).
    """
    PPolyPath, CappedVelocity, TOPPRA = _classes()
    lengths = np.array([p.pp.x[-1] - p.pp.x[0] for p in pieces])
    for p, ln in zip(pieces, lengths, strict=True):
        p.n = max(_MIN_PIECE_POINTS, int(round(n_total * ln / lengths.sum())))
        grid = np.linspace(p.pp.x[0], p.pp.x[-1], p.n)
        grid[0], grid[-1] = p.pp.x[0], p.pp.x[-1]
        # a free rest end is bounded by the velocity row of its neighbouring gridpoint: toppra's
        # sd^2 is linear in s over a segment, and a larger end value overshoots |v| inside the
        # first segment (1.75 times v_max on velocity-limited splines, 0.17 % below the optimum)
        with np.errstate(divide="ignore"):
            p.x_free_start = min(p.x_free_start,
                                 float(np.min((v / np.abs(p.pp(grid[1], 1))) ** 2)))
            p.x_free_end = min(p.x_free_end, float(np.min((v / np.abs(p.pp(grid[-2], 1))) ** 2)))
        p.algo = TOPPRA(
            [CappedVelocity(np.stack([-v, v], axis=1), X_CAP),
             _toppra().constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))],
            PPolyPath(p.pp), gridpoints=grid, parametrizer="ParametrizeConstAccel",
            solver_wrapper="seidel",
        )

    def passes(k):  # the robot keeps moving through the junction k | k+1
        return _passes(pieces[k].d_end, pieces[k + 1].d_start, eps)

    last = len(pieces) - 1
    for k in range(last, -1, -1):  # backward: controllable sets
        p = pieces[k]
        if k == last and sd_end is not None:
            top = min(sd_end, np.sqrt(X_CAP))
        elif k == last and w_end is not None and np.all(np.abs(p.d_end) > eps):
            top = min(w_end / _norm(p.d_end), np.sqrt(X_CAP))
        elif k == last or not passes(k):
            top = np.sqrt(p.x_free_end)
        else:
            nxt = pieces[k + 1]
            w = _norm(nxt.d_start) * np.sqrt(nxt.algo.K[0, 1])  # fastest joint speed there
            top = min(w / _norm(p.d_end), np.sqrt(X_CAP))
        p.algo.end_range = (0.0, top)
        K = p.algo.compute_controllable_sets(0.0, top)
        if np.isnan(K).any():
            raise _Fail("FailUncontrollable")

    for k, p in enumerate(pieces):  # forward: greedy, the start speed from what came before
        x_top = max(float(p.algo.K[0, 1]), 0.0)
        if k == 0 and sd_start is not None:
            sd0 = min(sd_start, np.sqrt(x_top))
        elif k == 0 and w_start is not None and np.all(np.abs(p.d_start) > eps):
            sd0 = min(w_start / _norm(p.d_start), np.sqrt(x_top))
        elif k > 0 and passes(k - 1):
            prev = pieces[k - 1]
            sd0 = min(_norm(prev.d_end) * prev.sd[-1] / _norm(p.d_start), np.sqrt(x_top))
        else:
            sd0 = np.sqrt(min(x_top, p.x_free_start))
        p.algo.compute_parameterization(sd0, 0.0)
        data = p.algo.problem_data
        if data.return_code.name != "Ok":
            raise _Fail(data.return_code.name)
        p.ss = np.asarray(data.gridpoints, dtype=float)
        p.sd = np.maximum(np.asarray(data.sd_vec, dtype=float), 0.0)


def _rest_phase(dist, speed, a, at_start):
    """Joint-space phase between rest and ``speed`` over ``dist`` (signed), as quadratic pieces.

    Returns a list of (dt, q_offset, v_start, acc) in physical units, q_offset from the rest
    point (start) or from the path point (end). Constant acceleration ``speed**2 / (2|dist|)``
    (<= a by construction) if ``speed > 0``, else a rest-to-rest triangle.
    """
    if dist == 0:
        return []
    sgn = np.sign(dist)
    d = abs(dist)
    if speed > 0:
        dt = 2.0 * d / speed
        acc = speed / dt
        return [(dt, 0.0, 0.0, sgn * acc)] if at_start else [(dt, 0.0, sgn * speed, -sgn * acc)]
    h = np.sqrt(d / a)
    return [(h, 0.0, 0.0, sgn * a), (h, sgn * d / 2, sgn * a * h, -sgn * a)]


@dataclass(frozen=True)
class _Motion:
    """The retimed motion: quadratic pre phases, toppra's path segments, quadratic post phases.

    Joint quantities are per joint (dof,); the pre and post phases exist for one joint only.
    """

    q_ref: np.ndarray
    scale_q: np.ndarray
    tau: float
    seg_t: np.ndarray  # dimensionless start time of each path segment (from the core's start)
    seg_dt: np.ndarray
    seg_s: np.ndarray
    seg_sd: np.ndarray
    seg_u: np.ndarray
    seg_piece: np.ndarray
    pps: tuple  # vector-valued PPolys q~(s) per piece
    pre: tuple  # ((t0, dt, q0, v0, acc), ...) physical, joint space
    post: tuple
    core_t0: float  # physical start time of the path segments
    core_dt: float  # physical duration of the path segments
    q_first: np.ndarray  # exact end positions (the first and last samples)
    q_last: np.ndarray
    s_lo: float = 0.0  # physical path parameter: s = s_lo + s_span * s~
    s_span: float = 1.0

    @property
    def duration(self):
        end = self.post[-1] if self.post else None
        return end[0] + end[1] if end else self.core_t0 + self.core_dt

    def locate(self, piece, s):
        """Segment index and dimensionless local time at which piece ``piece`` reaches ``s``."""
        segs = np.flatnonzero(self.seg_piece == piece)
        i = segs[np.clip(np.searchsorted(self.seg_s[segs], s, side="right") - 1, 0, segs.size - 1)]
        ds = np.maximum(s - self.seg_s[i], 0.0)
        sd0, u = self.seg_sd[i], self.seg_u[i]
        den = sd0 + np.sqrt(np.maximum(sd0 * sd0 + 2.0 * u * ds, 0.0))  # ds = sd0 t + u t^2/2
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(den > 0, 2.0 * ds / den, 0.0)
        return i, np.clip(tau, 0.0, self.seg_dt[i])

    def joint(self, seg, tau_in, order):
        """Joint derivatives 0..order (physical) at local dimensionless times of segments.

        Shape ``(order + 1, dof, len(seg))``.
        """
        sd0, u = self.seg_sd[seg], self.seg_u[seg]
        s = self.seg_s[seg] + sd0 * tau_in + 0.5 * u * tau_in**2
        sd = sd0 + u * tau_in
        d = np.zeros((order + 1, self.q_ref.size, s.size))
        for k, pp in enumerate(self.pps):
            m = self.seg_piece[seg] == k
            if m.any():
                for nu in range(order + 1):
                    d[nu][:, m] = pp(s[m], nu).T
        q_ref, scale_q = self.q_ref[:, None], self.scale_q[:, None]
        out = [q_ref + scale_q * d[0]]
        if order >= 1:
            out.append(d[1] * sd)
        if order >= 2:
            out.append(d[2] * sd**2 + d[1] * u)
        if order >= 3:  # u is constant in a segment; its jumps at gridpoints are Dirac jerks
            out.append(d[3] * sd**3 + 3.0 * d[2] * sd * u)
        for nu in range(1, order + 1):
            out[nu] = out[nu] * scale_q / self.tau**nu
        return np.stack(out)

    def evaluate(self, t, order):
        """Profiles (order + 1, dof, len(t)) at physical times t; one-sided limits at 0 and T,
        rest outside [0, T]."""
        out = np.zeros((order + 1, self.q_ref.size, t.size))
        T = self.duration
        out[0] = np.where(t < 0, self.q_first[:, None], self.q_last[:, None])
        inside = (t >= 0) & (t <= T)

        def phases(items, m_of):
            for t0, dt, q0, v0, acc in items:
                m = inside & m_of(t0, dt)
                if m.any():
                    x = t[m] - t0
                    vals = [q0 + v0 * x + 0.5 * acc * x * x, v0 + acc * x,
                            np.full(x.size, acc), np.zeros(x.size)]
                    out[:, 0, m] = np.stack(vals[: order + 1])

        phases(self.pre, lambda t0, dt: (t >= t0) & (t <= t0 + dt))
        core = inside & (t >= self.core_t0) & (t <= self.core_t0 + self.core_dt)
        if core.any():
            tt = (t[core] - self.core_t0) / self.tau
            seg = np.clip(np.searchsorted(self.seg_t, tt, side="right") - 1, 0, self.seg_t.size - 1)
            out[:, :, core] = self.joint(seg, np.clip(tt - self.seg_t[seg], 0.0,
                                                      self.seg_dt[seg]), order)
        phases(self.post, lambda t0, dt: (t > t0) & (t <= t0 + dt))
        if self.pre:  # the exact start, also where the core would round it
            out[0][:, t == 0] = self.q_first[:, None]
        if self.post or T > 0:
            out[0][:, t == T] = self.q_last[:, None]
        return out

    def time_at(self, s):
        """Physical times at which the path segments reach the physical path parameters s."""
        x = (np.asarray(s, dtype=float) - self.s_lo) / self.s_span
        starts = np.array([pp.x[0] for pp in self.pps])
        piece = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(self.pps) - 1)
        out = np.empty(x.size)
        for k in np.unique(piece):
            m = piece == k
            i, tau_k = self.locate(k, x[m])
            out[m] = self.core_t0 + (self.seg_t[i] + tau_k) * self.tau
        return out

    def via_time(self, q_via):
        for t0, dt, q0, v0, acc in self.pre:
            r = _quadratic_first_root(q0 - q_via, v0, 0.5 * acc, dt)
            if r is not None:
                return t0 + r
        y = (q_via - self.q_ref[0]) / self.scale_q[0]
        for k, pp in enumerate(self.pps):
            pp = PPoly(pp.c[..., 0], pp.x)  # one joint
            roots = np.atleast_1d(pp.solve(y, extrapolate=False))
            roots = roots[np.isfinite(roots)]
            if pp(pp.x[0]) == y:
                roots = np.append(roots, pp.x[0])
            if roots.size:
                i, tau_i = self.locate(k, np.array([roots.min()]))
                return self.core_t0 + (self.seg_t[i[0]] + tau_i[0]) * self.tau
        for t0, dt, q0, v0, acc in self.post:
            r = _quadratic_first_root(q0 - q_via, v0, 0.5 * acc, dt)
            if r is not None:
                return t0 + r
        return np.nan


def _quadratic_first_root(c, b, a2, dt):
    """Smallest x in [0, dt] with c + b x + a2 x^2 = 0, or None."""
    if c == 0:
        return 0.0
    roots = np.roots([a2, b, c]) if a2 != 0 else (np.array([-c / b]) if b != 0 else np.array([]))
    roots = np.real(roots[np.abs(np.imag(roots)) <= 1e-12 * (1 + np.abs(roots))])
    roots = roots[(roots >= -1e-12 * max(dt, 1e-300)) & (roots <= dt * (1 + 1e-12))]
    return float(np.clip(roots.min(), 0.0, dt)) if roots.size else None


@dataclass(frozen=True)
class RetimeResult:
    """Result of a toppra retiming (all times in s, limits in the units of the path).

    Attributes
    ----------
    duration : float
        Time-optimal duration found by toppra; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a toppra return code (``"FailUncontrollable"``, ``"ErrForwardPassFail"``, ...),
        ``"LimitViolation"`` (sampled |v| or |a| above ``LIMIT_FACTOR`` times the limit: a
        velocity jump in the path not given as a kink) or ``"error: <message>"``.
    gridpoints : int
        toppra gridpoints used (after retries, summed over pieces).
    solve_time : float
        Wall time of the whole call.
    peak_velocity, peak_acceleration : float
        Largest |q'|, |q''| of the motion, sampled 8 times per grid segment and at every path
        knot and knot midpoint.
    peak_jerk : float
        Largest |q'''| inside grid segments. toppra's path acceleration is constant per segment,
        so the joint acceleration jumps at every gridpoint (a Dirac jerk, unbounded); those
        jumps are ``accel_jump``, not part of ``peak_jerk``.
    accel_jump : float
        Largest jump of the joint acceleration at a gridpoint.
    toppra_duration : float
        The motion's duration whatever the status (nan if toppra failed).
    optimum : float
        Exact 1-DOF optimum of the same samples (:mod:`pipeline.baselines.optimum`).
    """

    duration: float
    status: str
    gridpoints: int
    solve_time: float
    peak_velocity: float = np.nan
    peak_acceleration: float = np.nan
    peak_jerk: float = np.nan
    accel_jump: float = np.nan
    toppra_duration: float = np.nan
    optimum: float = np.nan
    _motion: _Motion | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk of the motion: shape ``(order + 1, len(t))``.

        At rest at its end points outside ``[0, toppra_duration]`` (at 0 and at the end the
        one-sided limits); all nan if toppra failed. The jerk is the part inside grid segments
        (see ``peak_jerk``). This is toppra's ``ParametrizeConstAccel`` motion (constant path
        acceleration between gridpoints) evaluated vectorized, plus the trimmed end stretches.
        """
        return _evaluate(self._motion, t, order, 1)[:, 0]

    def via_time(self, q_via: float) -> float:
        """First time at which the motion is at position ``q_via``; nan if never (or failed)."""
        if self._motion is None:
            return np.nan
        return float(self._motion.via_time(float(q_via)))


def _evaluate(motion, t, order, dof):
    """``motion.evaluate`` with checks; all nan, shape (order + 1, dof, len(t)), without one."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if not 0 <= order <= 3:
        raise ValueError(f"order = {order}: allowed 0..3")
    if motion is None:
        return np.full((order + 1, dof, t.size), np.nan)
    return motion.evaluate(t, order)


def _failure(status, n, t0, optimum=np.nan):
    return RetimeResult(np.nan, status, int(n), time.perf_counter() - t0, optimum=optimum)


def _rest_motion(q):
    """The motion of a path that does not move: at rest at ``q`` (dof,), duration 0."""
    z1 = np.zeros(1)
    zero = PPoly(np.zeros((1, 1, q.size)), [0.0, 1.0])
    return _Motion(q, np.ones(q.size), 1.0, z1, z1, z1, z1, z1, np.zeros(1, int), (zero,), (), (),
                   0.0, 0.0, q, q)


def _scaled(pieces_q, q_ref, scale_q):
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


def _solve(pps, vt, at, n_req, w_start=None, w_end=None, sd_start=None, sd_end=None):
    """toppra on the dimensionless pieces, retried with ``RETRY_FACTORS``.

    Returns ``(status, gridpoints used, solved pieces)``.
    """
    d_max = np.max([np.max(np.abs(pp(np.union1d(pp.x, np.linspace(pp.x[0], pp.x[-1], 1001)), 1)),
                           axis=0) for pp in pps], axis=0)
    eps = REST_RTOL * d_max  # per joint
    status, n_used, pieces = "FailUncontrollable", n_req, None
    for f in RETRY_FACTORS:
        pieces = [_piece(pp, eps, at) for pp in pps]
        try:
            with _quiet_toppra(), np.errstate(all="ignore"):
                _solve_pieces(pieces, vt, at, max(_MIN_PIECE_POINTS, round(n_req * f)), eps,
                              w_start, w_end, sd_start, sd_end)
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


def _segments(pieces):
    """toppra's grid segments of all pieces (dimensionless); None if one has zero path speed."""
    seg = {k: [] for k in ("t", "dt", "s", "sd", "u", "piece")}
    t_acc = 0.0
    for k, p in enumerate(pieces):
        ds = np.diff(p.ss)
        with np.errstate(divide="ignore"):
            dt = 2.0 * ds / (p.sd[1:] + p.sd[:-1])
        seg["t"].append(t_acc + np.concatenate([[0.0], np.cumsum(dt)[:-1]]))
        seg["dt"].append(dt)
        seg["s"].append(p.ss[:-1])
        seg["sd"].append(p.sd[:-1])
        seg["u"].append((p.sd[1:] ** 2 - p.sd[:-1] ** 2) / (2.0 * ds))
        seg["piece"].append(np.full(dt.size, k))
        t_acc += float(np.sum(dt))
    arr = {k: np.concatenate(x) for k, x in seg.items()}
    arr["piece"] = arr["piece"].astype(int)
    return (arr, t_acc) if np.all(np.isfinite(arr["dt"])) else (None, t_acc)


def _core_motion(arr, t_acc, pps, q_ref, scale_q, tau, pre=(), post=(), q_first=None,
                 q_last=None, s_range=(0.0, 1.0)):
    t_pre = pre[-1][0] + pre[-1][1] if pre else 0.0
    return _Motion(q_ref, scale_q, tau, arr["t"], arr["dt"], arr["s"], arr["sd"], arr["u"],
                   arr["piece"], tuple(pps), tuple(pre), tuple(post), t_pre, t_acc * tau,
                   q_first, q_last, s_range[0], s_range[1] - s_range[0])


def _peaks(motion):
    """Per-joint peaks |v|, |a|, |j| and largest acceleration jump at a gridpoint, (dof,) each.

    Sampled 9 times per grid segment (ends included), at every path knot and knot midpoint, and
    exactly on the pre and post phases.
    """
    frac = np.linspace(0.0, 1.0, _SAMPLES_PER_SEGMENT + 1)
    nseg, dof = motion.seg_t.size, motion.q_ref.size
    prof = motion.joint(np.repeat(np.arange(nseg), frac.size),
                        (motion.seg_dt[:, None] * frac[None, :]).ravel(), 3)
    prof = prof.reshape(4, dof, nseg, frac.size)
    jump = np.max(np.abs(prof[2, :, 1:, 0] - prof[2, :, :-1, -1]), axis=1) if nseg > 1 \
        else np.zeros(dof)
    if motion.pre:
        jump = np.maximum(jump, np.abs(prof[2, :, 0, 0] - motion.pre[-1][4]))
    if motion.post:
        jump = np.maximum(jump, np.abs(prof[2, :, -1, -1] - motion.post[0][4]))
    extra = [prof.reshape(4, dof, -1)]
    for k, pp in enumerate(motion.pps):
        i, tau_k = motion.locate(k, np.concatenate([pp.x, 0.5 * (pp.x[1:] + pp.x[:-1])]))
        extra.append(motion.joint(i, tau_k, 3))
    prof = np.concatenate(extra, axis=2)
    peak_v, peak_a, peak_j = (np.max(np.abs(prof[nu]), axis=1) for nu in (1, 2, 3))
    for _, dt, _, v0, acc in (*motion.pre, *motion.post):
        peak_v = np.maximum(peak_v, abs(v0) + abs(acc) * dt)
        peak_a = np.maximum(peak_a, abs(acc))
    return peak_v, peak_a, peak_j, jump


def _retime(pieces_q, s_all, q_all, dq_all, v_max, a_max, gridpoints, t0, trimmed=(0.0, 0.0)):
    """Scale, solve (with retries) and pack. ``pieces_q``: PPoly q(s) per piece, physical.

    ``s_all, q_all, dq_all`` are the untrimmed samples: they give the exact optimum (the time
    unit) and the range of q. ``trimmed``: signed distances of the trimmed end stretches (from
    the first sample to the first piece; from the last piece to the last sample).
    """
    n_req = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    v, a = float(v_max), float(a_max)
    if not (v > 0 and a > 0):
        return _failure(f"error: limits must be > 0 (v_max = {v_max}, a_max = {a_max})", 0, t0)
    if n_req < 2:
        return _failure(f"error: gridpoints = {gridpoints}: need >= 2", 0, t0)
    scale_q = float(np.ptp(q_all))
    q_ref = float(q_all[0])
    tau = float(optimal_duration(breakpoints(q_all, dq_all, s_all), v, a)) if scale_q > 0 else 0.0
    if scale_q == 0 or tau == 0:
        motion = _rest_motion(np.array([q_ref]))
        return RetimeResult(0.0, "ok", 0, time.perf_counter() - t0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                            motion)
    pps = _scaled(pieces_q, q_ref, scale_q)
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    dist0, dist1 = (float(d) / scale_q for d in trimmed)  # trimmed stretches, dimensionless
    # the joint leaves/enters a trimmed stretch at most at the bang-bang speed sqrt(2 a d)
    w_start = w_end = None
    if dist0 != 0 and np.sign(pps[0](0.0, 1)[0]) == np.sign(dist0):
        w_start = min(np.sqrt(2.0 * at * abs(dist0)), vt)
    if dist1 != 0 and np.sign(pps[-1](1.0, 1)[0]) == np.sign(dist1):
        w_end = min(np.sqrt(2.0 * at * abs(dist1)), vt)

    opt = tau
    status, n_used, pieces = _solve(pps, np.array([vt]), np.array([at]), n_req, w_start, w_end)
    if status != "ok":
        return _failure(status, n_used, t0, opt)
    arr, t_acc = _segments(pieces)
    if arr is None:
        return _failure("error: zero path speed on a segment", n_used, t0, opt)

    # trimmed end stretches: joint-space quadratic phases matching toppra's end speeds
    speed0 = _norm(pieces[0].d_start) * pieces[0].sd[0] * scale_q / tau
    speed1 = _norm(pieces[-1].d_end) * pieces[-1].sd[-1] * scale_q / tau
    pre, t_pre = [], 0.0
    for dt, dq0, v0, acc in _rest_phase(dist0 * scale_q, speed0, a, True):
        pre.append((t_pre, dt, q_ref + dq0, v0, acc))
        t_pre += dt
    q_path_end = float(q_all[-1]) - float(trimmed[1])
    post, t_post = [], t_pre + t_acc * tau
    for dt, dq0, v0, acc in _rest_phase(dist1 * scale_q, speed1, a, False):
        post.append((t_post, dt, q_path_end + dq0, v0, acc))
        t_post += dt
    motion = _core_motion(arr, t_acc, pps, np.array([q_ref]), np.array([scale_q]), tau, pre, post,
                          np.array([q_ref]), np.array([float(q_all[-1])]))
    peak_v, peak_a, peak_j, jump = (float(x[0]) for x in _peaks(motion))
    T = motion.duration
    status = "LimitViolation" if peak_v > LIMIT_FACTOR * v or peak_a > LIMIT_FACTOR * a else "ok"
    return RetimeResult(T if status == "ok" else np.nan, status, n_used,
                        time.perf_counter() - t0, peak_v, peak_a, peak_j, jump, T, opt, motion)


def _trim(q, cuts, tol):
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


def _kinks(s, Q, dQ, name):
    """Check path samples (s (m,), Q and dQ (dof, m)); the indices that start a new piece.

    Raises ValueError (one line) on non-finite samples, decreasing s, a kink whose positions
    differ or a piece of fewer than 2 samples.
    """
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(dQ))):
        raise ValueError(f"s, {name}, d{name}_ds must be finite")
    ds = np.diff(s)
    if np.any(ds < 0) or not s[-1] > s[0]:
        raise ValueError("s must be non-decreasing with s[-1] > s[0]")
    cuts = np.flatnonzero(ds == 0) + 1
    scale = np.ptp(Q, axis=1)[:, None]
    if np.any(np.abs(Q[:, cuts] - Q[:, cuts - 1]) > 1e-9 * scale):
        raise ValueError(f"a repeated s (kink) needs equal {name} on both samples")
    if np.any(np.diff(cuts) < 2) or (cuts.size and (cuts[0] < 2 or cuts[-1] > s.size - 2)):
        raise ValueError("each piece between kinks needs >= 2 samples")
    return cuts


def retime_path(s, q, dq_ds, v_max, a_max, gridpoints=None) -> RetimeResult:
    """Time-optimal retiming of a sampled 1-DOF path q(s) under |v| <= v_max, |a| <= a_max.

    The path is the cubic Hermite interpolant of the samples with their exact derivative; on
    coarse samples it was more accurate than toppra's ``SplineInterpolator`` (31 samples of
    Williams' polynomial: +0.13 % vs +0.74 % at 1000 gridpoints; equal from ~400 samples). The
    joint starts and ends at rest. A velocity jump (kink) is given as two samples with the same
    ``s`` (left, then right limit of dq/ds); see the module docstring.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (any range; repeated only at kinks).
    q, dq_ds : array_like, shape (m,)
        Positions and exact path derivative dq/ds at ``s``.
    v_max, a_max : float
        Positive limits.
    gridpoints : int, optional
        toppra gridpoints (default ``DEFAULT_GRIDPOINTS``).

    Returns
    -------
    RetimeResult
        Never raises: bad input and toppra failures are statuses.
    """
    _classes()  # import toppra (~1 s the first time) outside the timed part
    t0 = time.perf_counter()
    try:
        s = np.asarray(s, dtype=float)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq_ds, dtype=float)
        if s.ndim != 1 or s.shape != q.shape or s.shape != dq.shape or s.size < 2:
            raise ValueError(f"s, q, dq_ds must be 1-D of one length >= 2 "
                             f"(got shapes {s.shape}, {q.shape}, {dq.shape})")
        cuts = _kinks(s, q[None], dq[None], "q")
        scale = float(np.ptp(q))
        i0, i1 = _trim(q, cuts, TRIM_RTOL * scale) if scale > 0 else (0, s.size - 1)
        bounds = np.concatenate([[i0], cuts[(cuts > i0) & (cuts <= i1)], [i1 + 1]])
        pieces = [CubicHermiteSpline(s[i:j], q[i:j], dq[i:j])
                  for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
    except ValueError as e:
        return _failure(f"error: {e}", 0, t0)
    return _retime(pieces, s, q, dq, v_max, a_max, gridpoints, t0,
                   (q[i0] - q[0], q[-1] - q[i1]))


def retime_waypoints(times, positions, v_max, a_max, gridpoints=None) -> RetimeResult:
    """Time-optimal retiming of the clamped cubic spline through the waypoints.

    The path is ``CubicSpline(times, positions, bc_type="clamped")`` (zero end slopes: rest
    ends) with s = time normalized to [0, 1], retimed like :func:`retime_path` (no resampling:
    toppra gets the spline itself). The waypoint times only shape the path; the via point is
    passed whenever that is optimal (``RetimeResult.via_time``).

    Parameters
    ----------
    times : array_like, shape (k,)
        Strictly increasing waypoint times, e.g. ``(0, t_v, t_s)``.
    positions : array_like, shape (k,)
        Waypoint positions, e.g. ``(q0, via, final)``.
    v_max, a_max : float
        Positive limits.
    gridpoints : int, optional
        toppra gridpoints (default ``DEFAULT_GRIDPOINTS``).

    Returns
    -------
    RetimeResult
    """
    _classes()
    t0 = time.perf_counter()
    try:
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if times.ndim != 1 or times.shape != positions.shape or times.size < 2:
            raise ValueError("times and positions must be 1-D of one length >= 2")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError("times and positions must be finite")
        if np.any(np.diff(times) <= 0):
            raise ValueError("times must be strictly increasing")
        sw = (times - times[0]) / (times[-1] - times[0])
        cs = CubicSpline(sw, positions, bc_type="clamped")
    except ValueError as e:
        return _failure(f"error: {e}", 0, t0)
    ss = np.union1d(np.linspace(0.0, 1.0, 2001), sw)  # for the exact optimum (time unit) only
    qs = cs(ss)
    qs[0], qs[-1] = positions[0], positions[-1]
    return _retime([cs], ss, qs, cs(ss, 1), v_max, a_max, gridpoints, t0)


# ----------------------------------------------------------------------------------------------
# several joints along one path
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JointRetimeResult:
    """Result of a multi-DOF toppra retiming (times in s, limits in the units of the path).

    Attributes
    ----------
    duration : float
        Time-optimal duration found by toppra; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a toppra return code (``"FailUncontrollable"``, ...), ``"LimitViolation"``
        (some joint's sampled |v| or |a| above ``LIMIT_FACTOR`` times its limit) or
        ``"error: <message>"``.
    gridpoints : int
        toppra gridpoints used (after retries, summed over pieces).
    solve_time : float
        Wall time of the whole call.
    lower_bound : float
        :func:`joint_lower_bound` of the same samples (also toppra's time unit).
    peak_velocity, peak_acceleration, peak_jerk, accel_jump : numpy.ndarray, shape (dof,)
        Per joint, sampled like :class:`RetimeResult`'s peaks (all nan on failure).
    toppra_duration : float
        The motion's duration whatever the status (nan if toppra failed).
    """

    duration: float
    status: str
    gridpoints: int
    solve_time: float
    lower_bound: float = np.nan
    peak_velocity: np.ndarray | None = None
    peak_acceleration: np.ndarray | None = None
    peak_jerk: np.ndarray | None = None
    accel_jump: np.ndarray | None = None
    toppra_duration: float = np.nan
    dof: int = 0
    _motion: _Motion | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk: shape ``(order + 1, dof, len(t))``.

        As :meth:`RetimeResult.evaluate`: at rest at the end points outside
        ``[0, toppra_duration]``, all nan if toppra failed. The jerk is the smooth part inside
        grid segments: ``ParametrizeConstAccel`` keeps the path acceleration constant between
        gridpoints, so the joint accelerations jump there (``accel_jump``; Dirac jerks, left
        out).
        """
        return _evaluate(self._motion, t, order, self.dof)

    def time_at(self, s) -> np.ndarray:
        """Times at which the motion reaches the path parameters ``s`` (nan if it failed).

        At a kink (repeated s) the time is the same for both sides.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self._motion is None:
            return np.full(s.size, np.nan)
        if self.toppra_duration == 0:
            return np.zeros(s.size)
        return self._motion.time_at(s)


def _joint_failure(status, n, t0, dof, lower=np.nan):
    nan = np.full(dof, np.nan)
    return JointRetimeResult(np.nan, status, int(n), time.perf_counter() - t0, lower, nan, nan, nan,
                             nan, dof=dof)


def _joint_samples(s, Q, dQ_ds, v_max=None, a_max=None):
    """Arrays ``s (m,), Q, dQ (dof, m), v, a (dof,)`` and the kink cuts; ValueError if bad."""
    s = np.asarray(s, dtype=float)
    Q = np.asarray(Q, dtype=float)
    dQ = np.asarray(dQ_ds, dtype=float)
    if s.ndim != 1 or s.size < 2 or Q.ndim != 2 or Q.shape != (Q.shape[0], s.size) \
            or dQ.shape != Q.shape or Q.shape[0] < 1:
        raise ValueError(f"s must be (m,) with m >= 2 and Q, dQ_ds (dof, m) "
                         f"(got shapes {s.shape}, {Q.shape}, {dQ.shape})")
    cuts = _kinks(s, Q, dQ, "Q")
    lim = []
    for name, x in (("v_max", v_max), ("a_max", a_max)):
        x = np.asarray(x, dtype=float)
        if x.shape != (Q.shape[0],) or not np.all(np.isfinite(x) & (x > 0)):
            raise ValueError(f"{name} must be {Q.shape[0]} finite numbers > 0 (got {x.tolist()})")
        lim.append(x)
    return s, Q, dQ, lim[0], lim[1], cuts


@dataclass
class _Stretch:
    """A trimmed end stretch solved outside toppra: one segment of constant path acceleration
    between rest and toppra's path speed (read by :func:`_segments` like a solved _Piece)."""

    ss: np.ndarray
    sd: np.ndarray


def _cut(pp, x):
    """The PPoly ``pp`` split at ``x`` (inside its range): the parts on either side."""
    i = int(np.clip(np.searchsorted(pp.x, x, side="right") - 1, 0, pp.x.size - 2))
    if x == pp.x[i]:
        return PPoly(pp.c[:, :i], pp.x[: i + 1]), PPoly(pp.c[:, i:], pp.x[i:])
    k = pp.c.shape[0] - 1
    taylor = np.stack([pp(x, k - m) / math.factorial(k - m) for m in range(k + 1)])
    return (PPoly(pp.c[:, : i + 1], np.append(pp.x[: i + 1], x)),
            PPoly(np.concatenate([taylor[:, None], pp.c[:, i + 1:]], axis=1),
                  np.concatenate([[x], pp.x[i + 1:]])))


def _stretch_speed(pp, vt, at, start):
    """Largest path speed at the inner end of a trimmed stretch ``pp`` (dimensionless).

    On the stretch sd^2 is linear in s, from 0 at the outer end (start of the path if ``start``)
    to x at the inner end: the joints' accelerations ``q~'' sd^2 + q~' u`` and velocities are x
    times functions of s, bounded on 65 samples.
    """
    s0, s1 = float(pp.x[0]), float(pp.x[-1])
    h = s1 - s0
    ss = np.linspace(s0, s1, 65)
    w = ((ss - s0) if start else (s1 - ss))[:, None] / h  # sd^2 / x
    d1, d2 = pp(ss, 1), pp(ss, 2)
    acc = d2 * w + d1 * ((0.5 if start else -0.5) / h)  # joint acceleration / x
    with np.errstate(divide="ignore", over="ignore"):  # -> inf, capped by X_CAP
        x = min(float(np.min(at / np.abs(acc))), float(np.min(vt * vt / (d1 * d1 * w))), X_CAP)
    return float(np.sqrt(x))


def joint_lower_bound(s, Q, dQ_ds, v_max, a_max) -> float:
    """A lower bound on the multi-DOF time-optimal duration along a path.

    The largest over joints of the exact 1-DOF optimum of that joint alone along the same path
    (:func:`pipeline.baselines.optimum.path_optimal_duration`): every joint must make its own
    motion within the limits, whatever the others do. Equal to the multi-DOF optimum when one
    joint moves.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (repeated only at kinks).
    Q, dQ_ds : array_like, shape (dof, m)
        Joint positions and exact path derivatives at ``s``.
    v_max, a_max : array_like, shape (dof,)
        Positive per-joint limits.

    Returns
    -------
    float
        0 for a path on which no joint moves.

    Raises
    ------
    ValueError
        On bad shapes, non-finite samples or limits that are not > 0.
    """
    s, Q, dQ, v, a, _ = _joint_samples(s, Q, dQ_ds, v_max, a_max)
    return max(path_optimal_duration(Q[j], v[j], a[j], dq_ds=dQ[j], s=s) for j in range(Q.shape[0]))


def retime_joint_path(s, Q, dQ_ds, v_max, a_max, gridpoints=None) -> JointRetimeResult:
    """Time-optimal retiming of a sampled multi-DOF path Q(s) under per-joint |v|, |a| limits.

    toppra (TOPPRA, ``JointVelocityConstraint`` and ``JointAccelerationConstraint``,
    ``ParametrizeConstAccel``) on the cubic Hermite interpolant of the samples with their exact
    derivatives, with the measures of the 1-DOF :func:`retime_path` (dimensionless: each joint
    divided by its range, time in units of :func:`joint_lower_bound`; sd^2 cap; free sd at rest
    ends; split at kinks, retries). End stretches where every joint stays within ``TRIM_RTOL``
    of its range from its end position are one segment of constant path acceleration from rest
    along the exact path, outside toppra; toppra's speed there is bounded so that the segment
    keeps the limits (without this, braking into a flat rest end, q - q_end ~ (s - 1)^3, broke
    |a| <= a_max by 2 % inside toppra's segments at any gridpoint count). A kink (two samples
    with the same ``s``) is passed without stopping only if the two slopes point the same way
    (then the joint velocities stay continuous); otherwise the robot stops there. Joints that do
    not move are allowed. The robot starts and ends at rest.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (any range; repeated only at kinks).
    Q, dQ_ds : array_like, shape (dof, m)
        Joint positions and exact path derivatives dQ/ds at ``s``.
    v_max, a_max : array_like, shape (dof,)
        Positive per-joint limits.
    gridpoints : int, optional
        toppra gridpoints (default ``DEFAULT_GRIDPOINTS``).

    Returns
    -------
    JointRetimeResult
        Never raises: bad input and toppra failures are statuses.
    """
    _classes()
    t0 = time.perf_counter()
    dof = int(np.shape(Q)[0]) if np.ndim(Q) == 2 else 0
    n_req = DEFAULT_GRIDPOINTS if gridpoints is None else int(gridpoints)
    try:
        s, Q, dQ, v, a, cuts = _joint_samples(s, Q, dQ_ds, v_max, a_max)
        if n_req < 2:
            raise ValueError(f"gridpoints = {gridpoints}: need >= 2")
        tau = joint_lower_bound(s, Q, dQ, v, a)
        bounds = np.concatenate([[0], cuts, [s.size]])
        pieces_q = [CubicHermiteSpline(s[i:j], Q[:, i:j].T, dQ[:, i:j].T)
                    for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
        # trimmed stretches, at most STRETCH_SEGMENTS grid segments long (first-order time error)
        i0, i1 = _trim(Q, cuts, TRIM_RTOL * np.ptp(Q, axis=1))
        ds_max = STRETCH_SEGMENTS * (s[-1] - s[0]) / n_req
        s_a, s_b = min(s[i0], s[0] + ds_max), max(s[i1], s[-1] - ds_max)
        pre, post = [], []
        if s[0] < s_a < min(s_b, pieces_q[0].x[-1]):
            pre, pieces_q[0] = _cut(pieces_q[0], s_a)
        if max(s_a, pieces_q[-1].x[0]) < s_b < s[-1]:
            pieces_q[-1], post = _cut(pieces_q[-1], s_b)
        pre, post = [pre] if pre else [], [post] if post else []
    except ValueError as e:
        return _joint_failure(f"error: {e}", 0, t0, dof)
    if tau == 0:
        zero = np.zeros(dof)
        return JointRetimeResult(0.0, "ok", 0, time.perf_counter() - t0, 0.0, zero, zero, zero,
                                 zero, 0.0, dof, _rest_motion(Q[:, 0].copy()))
    q_ref = Q[:, 0].copy()
    scale_q = np.ptp(Q, axis=1)
    scale_q = np.where(scale_q > 0, scale_q, 1.0)
    pps = _scaled(pre + pieces_q + post, q_ref, scale_q)
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    sd_start = _stretch_speed(pps[0], vt, at, True) if pre else None
    sd_end = _stretch_speed(pps[-1], vt, at, False) if post else None
    status, n_used, pieces = _solve(pps[len(pre): len(pps) - len(post)], vt, at, n_req,
                                    sd_start=sd_start, sd_end=sd_end)
    if status != "ok":
        return _joint_failure(status, n_used, t0, dof, tau)
    if pre:
        pieces.insert(0, _Stretch(pps[0].x[[0, -1]], np.array([0.0, pieces[0].sd[0]])))
    if post:
        pieces.append(_Stretch(pps[-1].x[[0, -1]], np.array([pieces[-1].sd[-1], 0.0])))
    arr, t_acc = _segments(pieces)
    if arr is None:
        return _joint_failure("error: zero path speed on a segment", n_used, t0, dof, tau)
    motion = _core_motion(arr, t_acc, pps, q_ref, scale_q, tau, q_first=q_ref,
                          q_last=Q[:, -1].copy(), s_range=(s[0], s[-1]))
    peak_v, peak_a, peak_j, jump = _peaks(motion)
    T = motion.duration
    bad = np.any(peak_v > LIMIT_FACTOR * v) or np.any(peak_a > LIMIT_FACTOR * a)
    status = "LimitViolation" if bad else "ok"
    return JointRetimeResult(T if status == "ok" else np.nan, status, n_used,
                             time.perf_counter() - t0, tau, peak_v, peak_a, peak_j, jump, T, dof,
                             motion)
