"""Jerk-limited time-optimal motion through the via point with ruckig (0.19.4, local solver).

The motion is two ruckig trajectories, q0 -> via -> final, from and to rest at the ends, joined
at a via state (velocity, acceleration) at the via point (two ``calculate()`` calls). What is
free at the via point makes three baselines (:data:`VARIANTS`):

- :func:`ruckig_through_via`: the via state given (default 0, 0: **a stop**; ``ruckig_stop``);
- :func:`ruckig_best_via`: the velocity searched over ``[-v_max, v_max]``, the acceleration 0
  (``ruckig_velocity``; before issue 15 the ``ruckig`` baseline);
- :func:`ruckig_free_via`: velocity and acceleration both free, chosen to minimize the total
  duration: the time-optimal jerk-limited motion through the via point (``ruckig``).

30 -> 180 -> 120 under |v| <= 283.3, |a| <= 1500, |j| <= 9000: stop 1.48253 s, velocity only
1.48237 s, free 1.32872 s (v = 0, a = -1500 at the via point). ruckig's own
``intermediate_positions`` would search the via state but sends the problem to a remote
service: it is never used here. With ``j_max = inf`` (accepted by ruckig) the acceleration may
jump and only the velocity at the via point matters: :func:`ruckig_free_via` is then
:func:`ruckig_best_via`, the acceleration-limited optimum (a via on the way costs nothing; each
leg rest to rest at a stop, :func:`pipeline.baselines.optimum.rest_to_rest_time`). 30 -> 180
-> 120 under |v| <= 200, |a| <= 500: 1.84282 s with jerk unlimited, 2.0500 s with |j| <= 5000
(stop), 1.95223 s (free). A leg costs a few us; :func:`ruckig_free_via` at most ~340 of them,
about 1 ms a case. On a point-to-point case the via point is the final one.

Through ``k`` via points the motion is ``k + 1`` legs (:func:`ruckig_through_waypoints`); the
searches over their via states, and the baselines' ``run`` functions for any ``k``, are
:mod:`pipeline.baselines.jerk_waypoints`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

__all__ = ["JerkResult", "Segment", "golden", "phase_peaks", "segment_pieces", "ruckig_through_via",
           "ruckig_best_via", "ruckig_free_via", "ruckig_through_waypoints", "VARIANTS", "Legs",
           "crossing_time", "EDGE"]

#: Evaluations of the 1-D searches (fixed: bounded and deterministic): a grid, then golden
#: section in the two cells around its best point.
GRID, GOLDEN_STEPS = 41, 40
#: Relative margin kept from |a| = sqrt(2 j_max v_max), where a state at rest at the via point
#: reaches v_max (roundoff there makes ruckig brake or reject).
EDGE = 1e-12


@dataclass(frozen=True)
class Segment:
    t0: float  # start time of the segment
    t: np.ndarray  # (7,) phase durations
    p: np.ndarray  # (8,) states at the phase boundaries
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray  # (7,) jerk of each phase

    @property
    def duration(self):
        return float(np.sum(self.t))


@dataclass(frozen=True)
class JerkResult:
    """Result of :func:`ruckig_through_via`, :func:`ruckig_best_via`, :func:`ruckig_free_via`
    (times in s).

    Attributes
    ----------
    duration : float
        Sum of the two segments' durations; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a ruckig result name (e.g. ``"ErrorInvalidInput"``) or ``"error: <msg>"``.
    solve_time : float
        Wall time of the two ``calculate()`` calls.
    via_time : float
        Time at the via point.
    peak_velocity, peak_acceleration : float
        Largest |v|, |a| of the motion (exact: phase boundaries and in-phase extrema).
    peak_jerk : float
        Largest |jerk| over phases of nonzero duration; ``inf`` when ``j_max = inf`` (the
        acceleration then jumps: its jerk is a Dirac impulse).
    via_velocity, via_acceleration : float
        The state at the via point (given, searched or, for a via point on the way, read from
        the motion); the first via point's for k via points.
    via_times, via_velocities, via_accelerations : tuple of float
        Time and state at each of the ``k`` via points (:func:`ruckig_through_waypoints`).
    """

    duration: float
    status: str
    solve_time: float
    via_time: float = np.nan
    peak_velocity: float = np.nan
    peak_acceleration: float = np.nan
    peak_jerk: float = np.nan
    via_velocity: float = 0.0
    via_acceleration: float = 0.0
    via_times: tuple = ()
    via_velocities: tuple = ()
    via_accelerations: tuple = ()
    _segments: tuple = field(default=(), repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def evaluate(self, t, order: int = 3) -> np.ndarray:
        """Position, velocity, acceleration, jerk at times ``t``: shape ``(order + 1, len(t))``.

        Evaluated exactly from ruckig's phase polynomials (the same values as
        ``Trajectory.at_time``). At rest at the end points outside ``[0, duration]``; all nan
        if the solve failed.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not 0 <= order <= 3:
            raise ValueError(f"order = {order}: allowed 0..3")
        if not self._segments:
            return np.full((order + 1, t.size), np.nan)
        out = np.zeros((order + 1, t.size))
        first, last = self._segments[0], self._segments[-1]
        out[0] = np.where(t <= 0, first.p[0], last.p[-1])
        for k, sg in enumerate(self._segments):
            end = sg.t0 + sg.duration
            m = (t >= sg.t0) & ((t < end) if k < len(self._segments) - 1 else (t <= end))
            m &= t >= 0
            if not m.any():
                continue
            x = t[m] - sg.t0
            edges = np.concatenate([[0.0], np.cumsum(sg.t)])
            ph = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 6)
            tau = x - edges[ph]
            p, v, a, j = sg.p[ph], sg.v[ph], sg.a[ph], sg.j[ph]
            vals = [p + tau * (v + tau * (a / 2 + tau * j / 6)), v + tau * (a + tau * j / 2),
                    a + tau * j, j]
            out[:, m] = np.stack(vals[: order + 1])
        return out


def segment_pieces(segments):
    """The phases of ruckig's segments as pieces: start times, durations (P,) and the states
    (q, v, a, j) at the start and end of each (4, P), as
    :func:`pipeline.baselines.result.piece_knots` takes them (the jerk jumps between phases; the
    acceleration too where ``j_max = inf``)."""
    t0, dt, first, last = [], [], [], []
    for sg in segments:
        edges = np.concatenate([[0.0], np.cumsum(sg.t)])
        p, v, a, j, tau = sg.p[:-1], sg.v[:-1], sg.a[:-1], sg.j, sg.t
        t0.append(sg.t0 + edges[:-1])
        dt.append(sg.t)
        first.append(np.stack([p, v, a, j]))
        last.append(np.stack([p + tau * (v + tau * (a / 2 + tau * j / 6)), v + tau * (a + tau * j / 2),
                              a + tau * j, j]))
    return np.concatenate(t0), np.concatenate(dt), np.concatenate(first, 1), np.concatenate(last, 1)


def _segment_from(traj, t0):
    prof = traj.profiles[0][0]
    if prof.brake.duration > 0:  # never from rest; kept exact only for brake-free profiles
        raise RuntimeError("ruckig returned a brake pre-trajectory")
    return Segment(float(t0), np.array(prof.t, dtype=float), np.array(prof.p, dtype=float),
                    np.array(prof.v, dtype=float), np.array(prof.a, dtype=float),
                    np.array(prof.j, dtype=float))


def phase_peaks(segments, j_max):
    """Exact peaks of |v|, |a| and |j| over the phases."""
    pv = pa = pj = 0.0
    for sg in segments:
        pv = max(pv, float(np.max(np.abs(sg.v))))
        pa = max(pa, float(np.max(np.abs(sg.a))))
        active = sg.t > 0
        if active.any():
            pj = max(pj, float(np.max(np.abs(sg.j[active]))))
            # in-phase velocity extremum where a + j tau = 0
            with np.errstate(divide="ignore", invalid="ignore"):
                tau = np.where(sg.j != 0, -sg.a[:-1] / sg.j, -1.0)
            inside = active & (tau > 0) & (tau < sg.t)
            if inside.any():
                ve = sg.v[:-1] + sg.a[:-1] * tau + 0.5 * sg.j * tau**2
                pv = max(pv, float(np.max(np.abs(ve[inside]))))
    if math.isinf(j_max):
        pj = math.inf
    return pv, pa, pj


def _solve_legs(pts, lim, v_vias, a_vias):
    """The legs through the via states (one per interior point of ``pts``), ruckig's exact
    phases: ``(segments, solve time)``, or ``(status, solve time)`` if a leg fails."""
    otg, inp = Ruckig(1), InputParameter(1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim[0]], [lim[1]], [lim[2]]
    vs, as_ = [0.0, *v_vias, 0.0], [0.0, *a_vias, 0.0]
    segments, t0, solve = [], 0.0, 0.0
    for i in range(len(pts) - 1):
        inp.current_position, inp.current_velocity, inp.current_acceleration = [pts[i]], [vs[i]], [as_[i]]
        inp.target_position, inp.target_velocity, inp.target_acceleration = ([pts[i + 1]], [vs[i + 1]],
                                                                             [as_[i + 1]])
        traj = Trajectory(1)
        tic = time.perf_counter()
        res = otg.calculate(inp, traj)
        solve += time.perf_counter() - tic
        if res not in (Result.Working, Result.Finished):
            return res.name, solve
        segments.append(_segment_from(traj, t0))
        t0 += float(traj.duration)
    return segments, solve


def _state_problem(v_max, a_max, j_max, v_via, a_via) -> str:
    """Why a via state keeps no limit-respecting motion through it ("" if it does): |a| <= a_max
    and |v| + a^2 / (2 j_max) <= v_max (arriving or leaving, the velocity moves on by
    a^2 / (2 j_max) before the acceleration can be 0)."""
    if abs(a_via) > a_max or abs(v_via) + a_via * a_via / (2.0 * j_max) > v_max * (1 + 1e-12):
        return (f"error: via state (v, a) = ({v_via:g}, {a_via:g}) outside |a| <= a_max = "
                f"{a_max:g}, |v| + a^2/(2 j_max) <= v_max = {v_max:g}")
    return ""


def ruckig_through_via(q0, via, final, v_max, a_max, j_max, via_velocity=0.0,
                       via_acceleration=0.0) -> JerkResult:
    """Time-optimal jerk-limited motion q0 -> via -> final, at rest at both ends and with
    velocity ``via_velocity`` and acceleration ``via_acceleration`` at the via point (default
    0, 0: a stop): :func:`ruckig_through_waypoints` through one via point.

    Parameters
    ----------
    q0, via, final : float
        Start, via and final positions.
    v_max, a_max : float
        Positive velocity and acceleration limits.
    j_max : float
        Positive jerk limit; ``inf`` gives the acceleration-limited optimum.
    via_velocity, via_acceleration : float
        The via state; it must keep the limits (|a| <= a_max, |v| + a^2/(2 j_max) <= v_max).

    Returns
    -------
    JerkResult
        Never raises: invalid input and ruckig errors are statuses.
    """
    return ruckig_through_waypoints((q0, via, final), v_max, a_max, j_max, (via_velocity,),
                                    (via_acceleration,))


def ruckig_through_waypoints(positions, v_max, a_max, j_max, via_velocities=None,
                             via_accelerations=None) -> JerkResult:
    """Time-optimal jerk-limited motion through ``positions`` (q0, theta_1, .., theta_k, S_f),
    at rest at both ends, one ruckig leg between consecutive waypoints, with the given states
    at the via points (default 0, 0 at each: a stop at every waypoint).

    Parameters
    ----------
    positions : sequence of float
        The waypoints, at least two.
    v_max, a_max, j_max : float
        As for :func:`ruckig_through_via`.
    via_velocities, via_accelerations : sequence of float, optional
        ``k`` via states, each keeping the limits.

    Returns
    -------
    JerkResult
        ``via_time``, ``via_velocity``, ``via_acceleration`` of the first via point; all of
        them in ``via_times``, ``via_velocities``, ``via_accelerations``. Never raises.
    """
    t_start = time.perf_counter()

    def fail(status):
        return JerkResult(np.nan, status, time.perf_counter() - t_start)

    try:
        pts = [float(x) for x in positions]
        lim = [float(v_max), float(a_max), float(j_max)]
        k = len(pts) - 2
        vs = [0.0] * k if via_velocities is None else [float(x) for x in via_velocities]
        as_ = [0.0] * k if via_accelerations is None else [float(x) for x in via_accelerations]
    except (TypeError, ValueError) as e:
        return fail(f"error: {e}")
    if k < 0 or len(vs) != k or len(as_) != k:
        return fail(f"error: {len(pts)} positions need {max(k, 0)} via states (got {len(vs)} "
                    f"velocities, {len(as_)} accelerations)")
    if not all(math.isfinite(x) for x in pts):
        return fail(f"error: positions must be finite (got {pts})")
    for name, x in zip(("v_max", "a_max", "j_max"), lim, strict=True):
        if not x > 0:
            return fail(f"error: {name} must be > 0 (got {x})")
    for v_via, a_via in zip(vs, as_, strict=True):
        if problem := _state_problem(*lim, v_via, a_via):
            return fail(problem)
    try:
        segments, solve = _solve_legs(pts, lim, vs, as_)
    except Exception as e:  # RuckigError and friends: first informative line
        lines = [x for x in str(e).splitlines() if x.strip() and not x.startswith("inp.")]
        return fail(f"error: {type(e).__name__}: {lines[-1] if lines else ''}".rstrip(": "))
    if isinstance(segments, str):
        return fail(segments)
    pv, pa, pj = phase_peaks(segments, lim[2])
    duration = segments[-1].t0 + segments[-1].duration
    times = tuple(sg.t0 + sg.duration for sg in segments[:-1])
    return JerkResult(duration, "ok", solve, times[0] if k else segments[0].duration, pv, pa, pj,
                      vs[0] if k else 0.0, as_[0] if k else 0.0, times, tuple(vs), tuple(as_),
                      _segments=tuple(segments))


class Legs:
    """The total duration through a via state (or ``k``: :meth:`chain`), for the searches
    (here and :mod:`pipeline.baselines.jerk_waypoints`): one solver reused, no result built.
    ``inf`` where ruckig rejects the state or would need a brake pre-trajectory (a state from
    which the limits cannot be kept): such states are infeasible, not errors."""

    def __init__(self, pts, lim):
        self.pts = pts
        self.otg, self.inp, self.traj = Ruckig(1), InputParameter(1), Trajectory(1)
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = ([x] for x in lim)
        self.calls = 0

    def leg(self, a, b, va, aa, vb, ab) -> float:
        inp = self.inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = [a], [va], [aa]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [b], [vb], [ab]
        self.calls += 1
        try:
            res = self.otg.calculate(inp, self.traj)
        except RuckigError:
            return math.inf
        if res not in (Result.Working, Result.Finished) or self.traj.profiles[0][0].brake.duration > 0:
            return math.inf
        return float(self.traj.duration)

    def __call__(self, v, a) -> float:
        q0, via, final = self.pts
        first = self.leg(q0, via, 0.0, 0.0, v, a)
        return first + self.leg(via, final, v, a, 0.0, 0.0) if first < math.inf else first

    def chain(self, vs, as_) -> float:
        """The total through ``k`` via states (any ``k``), ``inf`` as soon as one leg is."""
        v, a, total = [0.0, *vs, 0.0], [0.0, *as_, 0.0], 0.0
        for i in range(len(self.pts) - 1):
            total += self.leg(self.pts[i], self.pts[i + 1], v[i], a[i], v[i + 1], a[i + 1])
            if total == math.inf:
                break
        return total


def golden(f: Callable[[float], float], lo: float, hi: float) -> tuple[float, float]:
    """Smallest ``(f(x), x)`` found on [lo, hi]: :data:`GRID` points, then
    :data:`GOLDEN_STEPS` of golden section over the two cells around the best one."""
    xs = np.linspace(lo, hi, GRID)
    fs = [f(float(x)) for x in xs]
    k = int(np.argmin(fs))
    best = (fs[k], float(xs[k]))
    lo, hi = float(xs[max(k - 1, 0)]), float(xs[min(k + 1, len(xs) - 1)])
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = f(c), f(d)
    for _ in range(GOLDEN_STEPS):
        best = min(best, (fc, c), (fd, d), key=lambda p: p[0])
        if fc <= fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = f(d)
    return min(best, (fc, c), (fd, d), key=lambda p: p[0])


def _limits_or_status(q0, via, final, v_max, a_max, j_max):
    """``(stop, pts, lim)``: the stop at the via point (it validates the input) and the floats."""
    stop = ruckig_through_via(q0, via, final, v_max, a_max, j_max)
    if not stop.ok:
        return stop, None, None
    return stop, [float(q0), float(via), float(final)], [float(v_max), float(a_max), float(j_max)]


def ruckig_best_via(q0, via, final, v_max, a_max, j_max) -> JerkResult:
    """:func:`ruckig_through_via` with the via velocity that minimizes the total duration and
    zero acceleration at the via point (the ``ruckig_velocity`` baseline).

    The duration is evaluated on :data:`GRID` velocities in ``[-v_max, v_max]`` and the stop,
    then the best cell is refined by golden section (:data:`GOLDEN_STEPS`); each evaluation is
    two ``calculate()`` calls. Never worse than the stop at the via point.
    """
    t_start = time.perf_counter()
    stop, pts, lim = _limits_or_status(q0, via, final, v_max, a_max, j_max)
    if not stop.ok:
        return stop
    legs = Legs(pts, lim)
    _, v = min((stop.duration, 0.0), golden(lambda v: legs(v, 0.0), -lim[0], lim[0]),
               key=lambda p: p[0])
    best = ruckig_through_via(*pts, *lim, via_velocity=v) if v != 0.0 else stop
    return replace(best, solve_time=time.perf_counter() - t_start)


def crossing_time(sg: Segment, x: float) -> float:
    """When the monotone segment ``sg`` reaches position ``x`` (between its ends): bisection on
    the phase polynomial that contains it."""
    s = 1.0 if sg.p[-1] >= sg.p[0] else -1.0
    k = next((i for i in range(7) if s * (sg.p[i + 1] - x) >= 0), 6)
    p, v, a, j = (float(y[k]) for y in (sg.p, sg.v, sg.a, sg.j))
    lo, hi = 0.0, float(sg.t[k])
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if s * (p + mid * (v + mid * (a / 2 + mid * j / 6)) - x) < 0 else (lo, mid)
    return sg.t0 + float(np.sum(sg.t[:k])) + hi


def _direct(pts, lim) -> JerkResult:
    """The rest-to-rest motion q0 -> final, read as passing the via point (which lies between
    them) at its crossing time, with the state it has there."""
    r = ruckig_through_via(pts[0], pts[2], pts[2], *lim)
    if not r.ok:
        return r
    t = crossing_time(r._segments[0], pts[1])
    _, v, a = r.evaluate([t], order=2)[:, 0]  # within the limits but for roundoff (a cruise)
    v, a = (float(np.clip(x, -m, m)) for x, m in ((v, lim[0]), (a, lim[1])))
    return replace(r, via_time=t, via_velocity=v, via_acceleration=a, via_times=(t,),
                   via_velocities=(v,), via_accelerations=(a,))


def _turning_point(pts, lim) -> JerkResult:
    """The fastest motion that turns at the via point (v = 0 there): its acceleration searched
    over [-a_lim, 0] for a maximum at the via point, [0, a_lim] for a minimum, with
    ``a_lim = min(a_max, sqrt(2 j_max v_max))`` (beyond, the velocity would pass v_max)."""
    v_max, a_max, j_max = lim
    legs = Legs(pts, lim)
    a_lim = min(a_max, math.sqrt(2.0 * j_max * v_max) * (1 - EDGE))
    lo, hi = (-a_lim, 0.0) if pts[1] > pts[0] else (0.0, a_lim)
    _, a = golden(lambda a: legs(0.0, a), lo, hi)
    return ruckig_through_via(*pts, *lim, via_velocity=0.0, via_acceleration=a)


def ruckig_free_via(q0, via, final, v_max, a_max, j_max) -> JerkResult:
    """Time-optimal jerk-limited motion q0 -> via -> final, at rest at both ends, with velocity
    and acceleration at the via point free (the ``ruckig`` baseline).

    The total duration ``T(v, a)`` of the two legs is minimized over the via states (those that
    keep the limits: |a| <= a_max, |v| + a^2 / (2 j_max) <= v_max). The 2-D search reduces
    exactly to a point or a line (the set of rest-to-rest motions q0 -> final of a given
    duration within |v|, |a|, |j| is convex):

    - **via between q0 and final** (inclusive): the rest-to-rest optimum q0 -> final is
      monotone, so it passes the via point, and every motion through the via point is a motion
      q0 -> final: it is the optimum, read at its crossing (``T(v, a)`` has a cusp there, where
      a grid would struggle).
    - **via outside** (an interior extremum, e.g. 30 -> 180 -> 120, via above both ends): let
      x* be optimal (duration T*, maximum M >= via) and d the rest-to-rest optimum q0 -> final
      slowed to T* (still within the limits; its maximum max(q0, final) < via). The motions
      (1 - lambda) d + lambda x* keep the limits and the duration T*, and their maximum moves
      continuously from below via to M: one of them has its maximum exactly at the via point,
      i.e. v = 0 and a <= 0 there. So ``T* = min over a of T(0, a)``, a 1-D search
      (:data:`GRID` points + golden section over [-a_lim, 0]; on 189 random cases no better
      point on a 4001-point grid, at most one interior minimum).

    The velocity-only search (:func:`ruckig_best_via`) is a candidate too, so the result is
    never slower than it, nor than the stop. Bounded: at most ~170 durations (two
    ``calculate()`` calls each), ~1 ms a case. ``tests/baselines/test_ruckig.py`` compares it with an
    independent dense brute force over (v, a). With ``j_max = inf`` it is
    :func:`ruckig_best_via` (the acceleration may jump; ``via_acceleration`` 0).
    """
    t_start = time.perf_counter()
    stop, pts, lim = _limits_or_status(q0, via, final, v_max, a_max, j_max)
    velocity = ruckig_best_via(q0, via, final, v_max, a_max, j_max)
    if not stop.ok or math.isinf(lim[2]):
        return velocity
    between = (pts[1] - pts[0]) * (pts[2] - pts[1]) >= 0
    free = _direct(pts, lim) if between else _turning_point(pts, lim)
    best = min((r for r in (free, velocity) if r.ok), key=lambda r: r.duration)
    return replace(best, solve_time=time.perf_counter() - t_start)


#: The ``ruckig`` baselines' algorithms through one via point, by name: what is free there
#: (:data:`pipeline.baselines.jerk_waypoints.WAYPOINT_VARIANTS` for any number).
VARIANTS: dict[str, Callable[..., JerkResult]] = {
    "ruckig": ruckig_free_via, "ruckig_velocity": ruckig_best_via, "ruckig_stop": ruckig_through_via}
