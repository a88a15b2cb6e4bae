"""Time-optimal retiming of a 1-DOF path with toppra (|v| <= v_max, |a| <= a_max): a sampled path
(:func:`retime_path`, the ``toppra_path`` baseline) or the clamped spline through the waypoints
(:func:`retime_waypoints`, ``toppra_waypoints``); :func:`run_toppra_path` and
:func:`run_toppra_waypoints` run them as baselines.

toppra gets the path in one of two parameters (``parameter``):

* ``"arc"`` (default): arc length. In 1-DOF the geometric path is the sequence of its
  breakpoints (start, turning and stationary points, end:
  :func:`~pipeline.baselines.optimum.breakpoints`), so in arc length it is the polyline through
  them, with the robot at rest at every breakpoint (where dq/ds = 0 the joint is at rest for any
  finite path speed). Each leg is stretched to its optimal duration (:func:`_arc_pieces`), so
  dq/dsigma is constant on a leg and the optimal path speed between 1 and 2 everywhere: no flat
  stretch asks for an unbounded path speed (the known limit of the ``"s"`` parameter, +31 %
  after a via kink with a still-flat end term, :mod:`pipeline.baselines.toppra_setup`, is
  gone), and no short leg (a reversal of 1e-10 of the range) for a vanishing one. On a leg the
  optimal sd^2(sigma) is a trapezoid (linear pieces, kinks where the bang-bang motion
  switches), which toppra's constant path acceleration per grid segment follows exactly when
  those switching points are gridpoints (:func:`_arc_grid`): the first pass is ``ARC_POINTS``
  uniform gridpoints a leg plus the switching points. The path toppra gets is then the
  breakpoints, not the shape between them: the certificate checks toppra's solve, and
  :func:`~pipeline.baselines.optimum.breakpoints` is checked against exact extrema on its own.
* ``"s"``: the samples' own parameter (the cubic Hermite interpolant), with the measures of
  :mod:`pipeline.baselines.toppra_setup` (dimensionless units, sd^2 cap, trimmed flat ends, free
  sd at rest ends, kinks, retries); the first pass is ``START_GRIDPOINTS`` placed by the
  optimum (:func:`_first_grid`). The ``gridpoints=1000`` call in this parameter is the one every
  retiming made before certification.

Every result carries the exact optimum of the same samples (``optimum``) and is certified
against it (status ``ok``, ``refined`` or ``inaccurate (+x.x %)``). Measured in one run on the
fig8 shape map's 1,200 paths: arc 0.10-0.13x the cost of the fixed 1000-point ``"s"`` call,
all ok, |excess| <= 3e-8, 36 gridpoints on average (``"s"`` certified: 0.45-0.5x, 99 % ok, 1 %
refined); on 200 random C1 rest paths (``tests/baselines/test_time_optimal.py``'s generator,
derandomized) arc 200 ok, ``"s"`` certified 164 ok, 31 refined, 5 inaccurate (+3.2 % to
+8.6 %); on 300 random via-point cases (``tests/strategies.via_cases``, 277 C0) arc 288 ok of
288 with limits, ``"s"`` 164 ok, 68 refined, 52 inaccurate, 4 ``FailUncontrollable``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly

from .case import BaselineCase
from .optimum import breakpoints, optimal_duration, optimal_times, rest_to_rest_time
from .registry import BASELINES  # no cycle: the registry imports this module on first call
from .result import TRUSTED, BaselineResult, piece_knots
from .toppra_motion import (
    Motion,
    core_motion,
    evaluate_motion,
    motion_peaks,
    motion_segments,
    rest_motion,
    segment_profiles,
)
from .toppra_setup import (
    LIMIT_FACTOR,
    TRIM_RTOL,
    path_samples,
    scaled_pieces,
    solve_scaled,
    toppra_classes,
    trim_ends,
    vector_norm,
)
from .waypoints import single_via, waypoints

__all__ = ["ARC_POINTS", "CERT_RTOL", "GRIDPOINT_BUDGET", "PARAMETERS", "START_GRIDPOINTS",
           "RetimeResult", "retime_path", "retime_waypoints", "run_toppra_path",
           "run_toppra_waypoints"]

PARAMETERS = ("arc", "s")
"""The path parameters toppra can be given: arc length (default) or the samples' own ``s``."""

CERT_RTOL = 0.005
"""The stated tolerance: a retiming more than this (relative) above the exact optimum of its path
is refined, and flagged ``inaccurate`` if it stays above."""

START_GRIDPOINTS = 250
"""Gridpoints of a certified ``"s"`` retiming's first pass (placed by :func:`_first_grid`)."""

ARC_POINTS = 16
"""Uniform gridpoints a leg of a certified ``"arc"`` retiming's first pass (:func:`_arc_grid`)."""

GRIDPOINT_BUDGET = 6000
"""Gridpoints a certified retiming may spend over all its passes."""

UNIFORM_SHARE = 0.3
"""Share of the first grid's density that is uniform in s (the rest follows the optimum)."""

MAX_SPLIT = 8
"""A refinement splits a grid segment into at most this many."""

_AUX_POINTS = 2049  # samples of the optimum's clock that place the first grid


@dataclass(frozen=True)
class RetimeResult:
    """Result of a toppra retiming (all times in s, limits in the units of the path).

    Attributes
    ----------
    duration : float
        Time-optimal duration found by toppra; nan unless :attr:`ok`.
    status : str
        ``"ok"`` (within ``CERT_RTOL`` of the exact optimum at the first pass), ``"refined"``
        (within it after refinement), ``"inaccurate (+x.x %)"`` (still above it when the budget
        was spent, or at the fixed gridpoint count asked for; ``-x.x %`` below it), a toppra
        return code
        (``"FailUncontrollable"``, ``"ErrForwardPassFail"``, ...), ``"LimitViolation"`` (sampled
        |v| or |a| above ``LIMIT_FACTOR`` times the limit: a velocity jump in the path not given
        as a kink) or ``"error: <message>"``.
    gridpoints : int
        toppra gridpoints of the pass returned (after retries, summed over pieces).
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
    excess : float
        ``toppra_duration / optimum - 1``: the certificate (nan if toppra failed).
    passes : int
        toppra solves made (1 for a fixed gridpoint count).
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
    _motion: Motion | None = field(default=None, repr=False, compare=False)
    excess: float = np.nan
    passes: int = 1

    @property
    def ok(self) -> bool:
        """A trusted duration: ``"ok"`` or ``"refined"`` (:data:`~pipeline.baselines.result.TRUSTED`)."""
        return self.status in TRUSTED

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk of the motion: shape ``(order + 1, len(t))``.

        At rest at its end points outside ``[0, toppra_duration]`` (at 0 and at the end the
        one-sided limits); all nan if toppra failed. The jerk is the part inside grid segments
        (see ``peak_jerk``). This is toppra's ``ParametrizeConstAccel`` motion (constant path
        acceleration between gridpoints) evaluated vectorized, plus the trimmed end stretches.
        """
        return evaluate_motion(self._motion, t, order, 1)[:, 0]

    def via_time(self, q_via: float) -> float:
        """First time at which the motion is at position ``q_via``; nan if never (or failed)."""
        if self._motion is None:
            return np.nan
        return float(self._motion.via_time(float(q_via)))


def _failure(status, n, t0, optimum=np.nan):
    return RetimeResult(np.nan, status, int(n), time.perf_counter() - t0, optimum=optimum)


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
class _Path:
    """A 1-DOF path ready for toppra at any grid: dimensionless pieces and limits, the trimmed
    end stretches, the exact optimum ``tau`` (the time unit) and its clock."""

    pps: list
    v: float
    a: float
    tau: float
    q_ref: float
    scale_q: float
    dist: tuple  # trimmed end stretches (start, end), dimensionless and signed
    w_start: float | None
    w_end: float | None
    q_last: float
    clock: object  # dimensionless s -> the exact optimum's dimensionless time there
    stops: bool = False  # rest at every junction of pieces (arc length: every breakpoint)


def _piece_values(pps, x):
    """q~(x) of the pieces at dimensionless ``x`` (a kink's two sides have one position)."""
    starts = np.array([pp.x[0] for pp in pps])
    k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(pps) - 1)
    out = np.empty(x.size)
    for j in np.unique(k):
        out[k == j] = pps[j](x[k == j])[:, 0]
    return out


def _clock(pps, bp, s_turn, s_range, q_ref, scale_q, v, a, tau):
    """``clock(x)``: when the exact optimum (:func:`~pipeline.baselines.optimum.optimal_times`)
    through the breakpoints ``bp`` is at the path point of dimensionless ``x``, in units of
    ``tau``; ``s_turn``: the path parameter of the interior breakpoints."""
    lo, hi = s_range

    def clock(x):
        x = np.asarray(x, dtype=float)
        leg = np.searchsorted(s_turn, lo + (hi - lo) * x, side="right")
        return optimal_times(q_ref + scale_q * _piece_values(pps, x), leg, bp, v, a) / tau

    return clock


def _prepare(pieces_q, q_all, bp, s_turn, tau, v, a, trimmed, stops):
    """The :class:`_Path` of the pieces. ``q_all``: the untrimmed positions (the reference and
    the range of q); ``bp``, ``s_turn``: the breakpoints and the path parameter of the interior
    ones; ``tau`` (> 0): the exact optimum through them (the time unit); ``trimmed``: signed
    lengths of the trimmed end stretches; ``stops``: rest at every junction of pieces."""
    scale_q = float(np.ptp(q_all))
    q_ref = float(q_all[0])
    pps = scaled_pieces(pieces_q, q_ref, scale_q)
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    dist0, dist1 = (float(d) / scale_q for d in trimmed)
    # the joint leaves/enters a trimmed stretch at most at the bang-bang speed sqrt(2 a d)
    w_start = w_end = None
    if dist0 != 0 and np.sign(pps[0](0.0, 1)[0]) == np.sign(dist0):
        w_start = min(np.sqrt(2.0 * at * abs(dist0)), vt)
    if dist1 != 0 and np.sign(pps[-1](1.0, 1)[0]) == np.sign(dist1):
        w_end = min(np.sqrt(2.0 * at * abs(dist1)), vt)
    s_range = (float(pieces_q[0].x[0]), float(pieces_q[-1].x[-1]))
    clock = _clock(pps, bp, s_turn, s_range, q_ref, scale_q, v, a, tau)
    return _Path(pps, v, a, tau, q_ref, scale_q, (dist0, dist1), w_start, w_end,
                 float(q_all[-1]), clock, stops)


def _arc_pieces(bp, v, a):
    """The 1-DOF path in arc length, each leg stretched to its optimal duration: per leg between
    consecutive breakpoints ``bp`` (legs of length 0 left out) one linear piece q(sigma) that
    spans the leg's rest-to-rest optimum t_k (:func:`~pipeline.baselines.optimum.rest_to_rest_time`),
    slope D_k / t_k (its mean speed), so that the optimal path speed is between 1 and 2 on every
    leg (1 + v^2 / (a D) on a trapezoid, 2 on a triangle) however short the leg. Returns the
    pieces, the breakpoints kept and sigma at them (seconds; sigma[-1] is the optimum)."""
    bp = bp[np.concatenate([[True], np.diff(bp) != 0])]
    legs = np.diff(bp)
    t_leg = rest_to_rest_time(legs, v, a)
    sigma = np.concatenate([[0.0], np.cumsum(t_leg)])
    return [PPoly(np.array([[d / tk], [q]]), sigma[k: k + 2])
            for k, (d, tk, q) in enumerate(zip(legs, t_leg, bp[:-1], strict=True))], bp, sigma


def _arc_grid(bp, sigma, v, a, n):
    """``n`` uniform gridpoints a leg of the path of :func:`_arc_pieces` (dimensionless) plus
    the points where the exact optimum switches: it accelerates at ``a`` over the first
    ``d = min(v^2 / (2 a), D / 2)`` of a leg of length D and brakes over the last ``d``, so its
    sd^2 is linear between those points (q is linear in sigma on a leg) and toppra's (linear
    per grid segment) can follow it exactly."""
    legs = np.abs(np.diff(bp))
    x = sigma / sigma[-1]  # as scaled_pieces makes the pieces' ends
    d_acc = np.diff(x) * np.minimum(v * v / (2.0 * a), legs / 2.0) / legs
    grid = np.unique(np.concatenate([np.linspace(x[k], x[k + 1], n) for k in range(legs.size)]
                                    + [x[:-1] + d_acc, x[1:] - d_acc]))
    keep = np.concatenate([[True], np.diff(grid) > 1e-12])  # no sliver segments
    keep[-1] = True
    keep[-2] &= grid[-1] - grid[-2] > 1e-12
    return grid[keep]


def _solve(path: _Path, n, grid, t0, peaks=True) -> RetimeResult:
    """toppra (with retries) on ``grid`` (or ``n`` uniform gridpoints) and the motion packed;
    status ``"ok"`` or why not (the certificate is :func:`_certified`'s); the peaks (and the
    ``LimitViolation`` check, :func:`_checked`) only if ``peaks``."""
    v, a, tau, scale_q, q_ref = path.v, path.a, path.tau, path.scale_q, path.q_ref
    vt, at = v * tau / scale_q, a * tau * tau / scale_q
    status, n_used, pieces = solve_scaled(path.pps, np.array([vt]), np.array([at]), n,
                                          path.w_start, path.w_end, grid=grid, stops=path.stops)
    if status != "ok":
        return _failure(status, n_used, t0, tau)
    arr, t_acc = motion_segments(pieces)
    if arr is None:
        return _failure("error: zero path speed on a segment", n_used, t0, tau)

    # trimmed end stretches: joint-space quadratic phases matching toppra's end speeds
    dist0, dist1 = path.dist
    speed0 = vector_norm(pieces[0].d_start) * pieces[0].sd[0] * scale_q / tau
    speed1 = vector_norm(pieces[-1].d_end) * pieces[-1].sd[-1] * scale_q / tau
    pre, t_pre = [], 0.0
    for dt, dq0, v0, acc in _rest_phase(dist0 * scale_q, speed0, a, True):
        pre.append((t_pre, dt, q_ref + dq0, v0, acc))
        t_pre += dt
    q_path_end = path.q_last - dist1 * scale_q
    post, t_post = [], t_pre + t_acc * tau
    for dt, dq0, v0, acc in _rest_phase(dist1 * scale_q, speed1, a, False):
        post.append((t_post, dt, q_path_end + dq0, v0, acc))
        t_post += dt
    motion = core_motion(arr, t_acc, path.pps, np.array([q_ref]), np.array([scale_q]), tau, pre,
                         post, np.array([q_ref]), np.array([path.q_last]))
    T = motion.duration
    res = RetimeResult(T, "ok", n_used, time.perf_counter() - t0, toppra_duration=T, optimum=tau,
                       _motion=motion, excess=T / tau - 1.0)
    return _checked(res, path) if peaks else res


def _checked(res: RetimeResult, path: _Path) -> RetimeResult:
    """``res`` with its motion's peaks, a ``"LimitViolation"`` if they break the limits."""
    peak_v, peak_a, peak_j, jump = (float(x[0]) for x in motion_peaks(res._motion))
    bad = peak_v > LIMIT_FACTOR * path.v or peak_a > LIMIT_FACTOR * path.a
    return replace(res, duration=np.nan if bad else res.duration,
                   status="LimitViolation" if bad else res.status, peak_velocity=peak_v,
                   peak_acceleration=peak_a, peak_jerk=peak_j, accel_jump=jump)


def _first_grid(clock, n, share=UNIFORM_SHARE):
    """``n`` gridpoints on [0, 1] where toppra needs them on this path's optimum.

    toppra's error accumulates where the optimum's squared path speed x*(s) = sd*^2 bends: per
    segment of length h it loses about h^3 |x*''| / x*^(3/2) of time, so the grid density that
    equidistributes the loss is ``sqrt(|x*''| / x*^(3/2))`` (x* from the exact optimum's clock;
    its top 1 % capped at 10 times the 99th percentile), mixed with a uniform share ``share``.
    On 50 fig8-shape-map paths: 200 points so placed were +0.46 % (median), as good as 300
    uniform ones.
    """
    x = np.linspace(0.0, 1.0, _AUX_POINTS)
    t = np.maximum.accumulate(clock(x))
    h = x[1] - x[0]
    xm = 0.5 * (x[1:] + x[:-1])
    X = (h / np.maximum(np.diff(t), 1e-15 * h)) ** 2  # x* per aux interval
    with np.errstate(over="ignore", invalid="ignore"):
        phi = np.abs(np.gradient(np.gradient(X, xm), xm)) / np.maximum(X, 1e-12) ** 1.5
    phi = np.where(np.isfinite(phi), phi, 0.0)
    phi = np.minimum(phi, 10.0 * np.quantile(phi, 0.99))
    dens = np.sqrt(phi)
    dens = share + (1.0 - share) * (dens / dens.mean() if dens.mean() > 0 else 1.0)
    w = np.concatenate([[0.0], np.cumsum(dens)])
    grid = np.interp(np.linspace(0.0, w[-1], int(n)), w, x)
    grid[0], grid[-1] = 0.0, 1.0
    return grid


def _segment_ends(motion):
    """Dimensionless path parameter at the start and the end of every grid segment."""
    s0 = motion.seg_s
    ends = np.array([pp.x[-1] for pp in motion.pps])[motion.seg_piece]
    s1 = np.where(np.append(motion.seg_piece[1:] == motion.seg_piece[:-1], False),
                  np.append(s0[1:], 0.0), ends)
    return s0, s1


def _refined_grid(res: RetimeResult, path: _Path, rtol):
    """The grid of ``res`` with its segments split where toppra loses time on the optimum or
    breaks the limits.

    A segment's loss is its duration minus the exact optimum's time between its ends (both
    dimensionless, in units of the optimum); toppra's error is first order in the segment
    length, so a segment is split into ``ceil(loss / target)`` parts (at most ``MAX_SPLIT``),
    ``target = rtol / (2 * segments)``. A segment where the sampled |v| or |a| is above the
    limit by more than ``rtol`` is split into ``MAX_SPLIT``; if nothing is split, every segment
    is split in two.
    """
    m = res._motion
    s0, s1 = _segment_ends(m)
    loss = m.seg_dt - (path.clock(s1) - path.clock(s0))
    parts = np.clip(np.ceil(loss / (0.5 * rtol / s0.size)), 1, MAX_SPLIT).astype(int)
    prof = segment_profiles(m)[:, 0]
    over = (np.max(np.abs(prof[1]), axis=1) > path.v * (1 + rtol)) \
        | (np.max(np.abs(prof[2]), axis=1) > path.a * (1 + rtol))
    parts[over] = MAX_SPLIT
    if np.all(parts == 1):
        parts[:] = 2
    new = [np.linspace(a, b, k + 1)[1:-1] for a, b, k in zip(s0, s1, parts, strict=True) if k > 1]
    return np.unique(np.concatenate([s0, s1, *new]))


def _inaccurate(excess):
    return f"inaccurate ({100 * excess:+.1f} %)"


def _certified(path: _Path, rtol, grid, budget, t0) -> RetimeResult:
    """toppra from the first ``grid`` (:func:`_arc_grid` or :func:`_first_grid`), refined
    (:func:`_refined_grid`) until within ``rtol`` of the exact optimum (either side) or
    ``budget`` gridpoints (all passes) are spent.

    Status ``"ok"`` (first pass within ``rtol``), ``"refined"`` (a later pass) or
    ``"inaccurate (+x.x %)"`` (the best pass, still outside; ``-`` if below the optimum: limits
    broken between gridpoints); a toppra failure on every pass keeps the last pass's status.
    Peaks are computed for a pass within ``rtol`` (a ``LimitViolation`` there is refined too)
    and for the result.
    """
    spent, passes, best = 0, 0, None
    while True:
        res = _solve(path, grid.size, grid, t0, peaks=False)
        spent, passes = spent + res.gridpoints, passes + 1
        if res._motion is not None and abs(res.excess) <= rtol:
            res = _checked(res, path)
            if res.ok:
                best = res
                break
        elif res._motion is not None and (best is None or abs(res.excess) < abs(best.excess)):
            best = res
        grid = _refined_grid(res, path, rtol) if res._motion is not None \
            else np.unique(np.concatenate([grid, 0.5 * (grid[1:] + grid[:-1])]))
        if spent + grid.size > budget:
            break
    if best is None:
        return replace(res, passes=passes, solve_time=time.perf_counter() - t0)
    if abs(best.excess) > rtol:
        best = _checked(best, path)
        if not best.ok:
            return replace(best, passes=passes, solve_time=time.perf_counter() - t0)
    status = "ok" if passes == 1 else "refined" if abs(best.excess) <= rtol \
        else _inaccurate(best.excess)
    duration = best.toppra_duration if status in TRUSTED else np.nan
    return replace(best, status=status, duration=duration, passes=passes,
                   solve_time=time.perf_counter() - t0)


def _retime(parameter, pieces_q, s_all, q_all, dq_all, v_max, a_max, gridpoints, t0,
            trimmed=(0.0, 0.0), rtol=CERT_RTOL, budget=GRIDPOINT_BUDGET):
    """Check the limits, prepare the path in ``parameter`` (``pieces_q``: PPoly q(s) per piece,
    physical, for ``"s"``; built here for ``"arc"``), then one uniform pass at ``gridpoints``
    or (None) a certified retiming (:func:`_certified`)."""
    v, a = float(v_max), float(a_max)
    if not (v > 0 and a > 0):
        return _failure(f"error: limits must be > 0 (v_max = {v_max}, a_max = {a_max})", 0, t0)
    if gridpoints is not None and int(gridpoints) < 2:
        return _failure(f"error: gridpoints = {gridpoints}: need >= 2", 0, t0)
    bp, idx = breakpoints(q_all, dq_all, s_all, return_index=True)
    tau = float(optimal_duration(bp, v, a)) if np.ptp(q_all) > 0 else 0.0
    if tau == 0:
        motion = rest_motion(np.array([float(q_all[0])]))
        return RetimeResult(0.0, "ok", 0, time.perf_counter() - t0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                            motion, excess=0.0)
    if parameter == "arc":
        pieces_q, bp, sigma = _arc_pieces(bp, v, a)
        path = _prepare(pieces_q, q_all, bp, sigma[1:-1], tau, v, a, (0.0, 0.0), True)
    else:
        path = _prepare(pieces_q, q_all, bp, s_all[idx[1:-1]], tau, v, a, trimmed, False)
    if gridpoints is None:
        grid = _arc_grid(bp, sigma, v, a, ARC_POINTS) if parameter == "arc" \
            else _first_grid(path.clock, START_GRIDPOINTS)
        return _certified(path, rtol, grid, budget, t0)
    res = _solve(path, int(gridpoints), None, t0)
    if res.ok and abs(res.excess) > rtol:
        return replace(res, status=_inaccurate(res.excess), duration=np.nan)
    return res


def _check_parameter(parameter):
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter = {parameter!r}: allowed {', '.join(map(repr, PARAMETERS))}")


def retime_path(s, q, dq_ds, v_max, a_max, gridpoints=None, *, parameter="arc", rtol=CERT_RTOL,
                budget=GRIDPOINT_BUDGET) -> RetimeResult:
    """Time-optimal retiming of a sampled 1-DOF path q(s) under |v| <= v_max, |a| <= a_max.

    The path is the cubic Hermite interpolant of the samples with their exact derivative; on
    coarse samples it was more accurate than toppra's ``SplineInterpolator`` (31 samples of
    Williams' polynomial: +0.13 % vs +0.74 % at 1000 gridpoints; equal from ~400 samples). The
    joint starts and ends at rest. A velocity jump (kink) is given as two samples with the same
    ``s`` (left, then right limit of dq/ds); see :mod:`pipeline.baselines.toppra_setup`.

    Parameters
    ----------
    s : array_like, shape (m,)
        Path parameter, non-decreasing (any range; repeated only at kinks).
    q, dq_ds : array_like, shape (m,)
        Positions and exact path derivative dq/ds at ``s``.
    v_max, a_max : float
        Positive limits.
    gridpoints : int, optional
        One pass at this many uniform gridpoints (status ``"ok"`` or ``"inaccurate"`` by
        ``rtol``, no refinement); default: certified against the exact optimum (``_certified``:
        a first grid where the optimum needs it, refined within ``budget``).
    parameter : str
        The path parameter toppra gets: ``"arc"`` (arc length) or ``"s"`` (the samples'; see the
        module docstring).
    rtol, budget : float, int
        The tolerance on ``|duration / optimum - 1|`` and the gridpoints all passes may spend.

    Returns
    -------
    RetimeResult
        Never raises: bad input and toppra failures are statuses.
    """
    toppra_classes()  # import toppra (~1 s the first time) outside the timed part
    t0 = time.perf_counter()
    try:
        _check_parameter(parameter)
        s = np.asarray(s, dtype=float)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq_ds, dtype=float)
        if s.ndim != 1 or s.shape != q.shape or s.shape != dq.shape or s.size < 2:
            raise ValueError(f"s, q, dq_ds must be 1-D of one length >= 2 "
                             f"(got shapes {s.shape}, {q.shape}, {dq.shape})")
        s, Q, dQ, cuts = path_samples(s, q[None], dq[None], "q")
        q, dq = Q[0], dQ[0]
        pieces, trimmed = _hermite_pieces(s, q, dq, cuts) if parameter == "s" else (None, None)
    except ValueError as e:
        return _failure(f"error: {e}", 0, t0)
    return _retime(parameter, pieces, s, q, dq, v_max, a_max, gridpoints, t0, trimmed, rtol,
                   budget)


def _hermite_pieces(s, q, dq, cuts):
    """The ``"s"`` path: cubic Hermite pieces between kinks after trimming the flat end
    stretches (:func:`~pipeline.baselines.toppra_setup.trim_ends`), and the signed lengths of
    those stretches."""
    scale = float(np.ptp(q))
    i0, i1 = trim_ends(q, cuts, TRIM_RTOL * scale) if scale > 0 else (0, s.size - 1)
    bounds = np.concatenate([[i0], cuts[(cuts > i0) & (cuts <= i1)], [i1 + 1]])
    pieces = [CubicHermiteSpline(s[i:j], q[i:j], dq[i:j])
              for i, j in zip(bounds[:-1], bounds[1:], strict=True)]
    return pieces, (q[i0] - q[0], q[-1] - q[i1])


def retime_waypoints(times, positions, v_max, a_max, gridpoints=None, *, parameter="arc",
                     rtol=CERT_RTOL, budget=GRIDPOINT_BUDGET) -> RetimeResult:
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
    gridpoints, parameter, rtol, budget
        As for :func:`retime_path`.

    Returns
    -------
    RetimeResult
    """
    toppra_classes()
    t0 = time.perf_counter()
    try:
        _check_parameter(parameter)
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
    return _retime(parameter, [cs], ss, qs, cs(ss, 1), v_max, a_max, gridpoints, t0, (0.0, 0.0),
                   rtol, budget)



def _baseline(res: RetimeResult, via: float, name: str) -> BaselineResult:
    """A retiming as the baseline ``name``'s result, whatever the status, with the extras
    ``gridpoints``, ``solve_time``, ``excess`` (over the exact optimum of the same path: the
    certificate) and ``passes`` that its registry entry lists as columns."""
    extras = {"gridpoints": res.gridpoints, "solve_time": res.solve_time, "excess": res.excess,
              "passes": res.passes}
    extras = {k: x for k, x in extras.items() if k in BASELINES[name].columns}
    if not res.ok:
        return BaselineResult(status=str(res.status), solve_time=res.solve_time, extras=extras)
    t0, dt, first, last = res._motion.pieces()
    return BaselineResult(res.duration, res.status, res.solve_time,
                          res.via_time(via) if np.isfinite(via) else np.nan, extras,
                          profile=res.evaluate, **piece_knots(t0, dt, first[:, 0], last[:, 0]))


def run_toppra_path(case: BaselineCase) -> BaselineResult:
    """The ``toppra_path`` baseline: the homotopy's own path (cached on the case), retimed and
    certified against its exact optimum (status ``ok``, ``refined`` or ``inaccurate``)."""
    return _baseline(retime_path(*case.path, case.v_max, case.a_max), single_via(case),
                     "toppra_path")


def run_toppra_waypoints(case: BaselineCase) -> BaselineResult:
    """The ``toppra_waypoints`` baseline: the clamped spline through every waypoint (any number
    of via points, :func:`~pipeline.baselines.waypoints.waypoints`), retimed and certified
    against the exact optimum along that spline (as ``toppra_path``)."""
    times, pos = waypoints(case)
    return _baseline(retime_waypoints(times, pos, case.v_max, case.a_max), single_via(case),
                     "toppra_waypoints")
