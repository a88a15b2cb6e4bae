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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from .case import BaselineCase
from .result import BaselineResult

__all__ = ["JerkResult", "Segment", "golden", "phase_peaks", "ruckig_through_via", "ruckig_best_via",
           "ruckig_free_via", "VARIANTS", "run_ruckig", "run_ruckig_velocity", "run_ruckig_stop"]

#: Evaluations of the 1-D searches (fixed: bounded and deterministic): a grid, then golden
#: section in the two cells around its best point.
GRID, GOLDEN_STEPS = 41, 40
#: Relative margin kept from |a| = sqrt(2 j_max v_max), where a state at rest at the via point
#: reaches v_max (roundoff there makes ruckig brake or reject).
_EDGE = 1e-12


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
        the motion).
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


def _solve_legs(pts, lim, v_via, a_via):
    """The two legs through the via state, ruckig's exact phases: ``(segments, solve time)``."""
    otg, inp = Ruckig(1), InputParameter(1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim[0]], [lim[1]], [lim[2]]
    segments, t0, solve = [], 0.0, 0.0
    for a, b, va, aa, vb, ab in ((pts[0], pts[1], 0.0, 0.0, v_via, a_via),
                                 (pts[1], pts[2], v_via, a_via, 0.0, 0.0)):
        inp.current_position, inp.current_velocity, inp.current_acceleration = [a], [va], [aa]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [b], [vb], [ab]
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
    0, 0: a stop).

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
    t_start = time.perf_counter()

    def fail(status):
        return JerkResult(np.nan, status, time.perf_counter() - t_start)

    try:
        pts = [float(q0), float(via), float(final)]
        lim = [float(v_max), float(a_max), float(j_max)]
        v_via, a_via = float(via_velocity), float(via_acceleration)
    except (TypeError, ValueError) as e:
        return fail(f"error: {e}")
    if not all(math.isfinite(x) for x in pts):
        return fail(f"error: positions must be finite (got {pts})")
    for name, x in zip(("v_max", "a_max", "j_max"), lim, strict=True):
        if not x > 0:
            return fail(f"error: {name} must be > 0 (got {x})")
    if problem := _state_problem(*lim, v_via, a_via):
        return fail(problem)
    try:
        segments, solve = _solve_legs(pts, lim, v_via, a_via)
    except Exception as e:  # RuckigError and friends: first informative line
        lines = [x for x in str(e).splitlines() if x.strip() and not x.startswith("inp.")]
        return fail(f"error: {type(e).__name__}: {lines[-1] if lines else ''}".rstrip(": "))
    if isinstance(segments, str):
        return fail(segments)
    pv, pa, pj = phase_peaks(segments, lim[2])
    duration = segments[-1].t0 + segments[-1].duration
    return JerkResult(duration, "ok", solve, segments[0].duration, pv, pa, pj, v_via, a_via,
                      _segments=tuple(segments))


class _Legs:
    """The total duration through a via state, for the searches: one solver reused, no result
    built. ``inf`` where ruckig rejects the state or would need a brake pre-trajectory (a state
    from which the limits cannot be kept): such states are infeasible, not errors."""

    def __init__(self, pts, lim):
        self.q0, self.via, self.final = pts
        self.otg, self.inp, self.traj = Ruckig(1), InputParameter(1), Trajectory(1)
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = ([x] for x in lim)
        self.calls = 0

    def _leg(self, a, b, va, aa, vb, ab) -> float:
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
        first = self._leg(self.q0, self.via, 0.0, 0.0, v, a)
        return first + self._leg(self.via, self.final, v, a, 0.0, 0.0) if first < math.inf else first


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
    legs = _Legs(pts, lim)
    _, v = min((stop.duration, 0.0), golden(lambda v: legs(v, 0.0), -lim[0], lim[0]),
               key=lambda p: p[0])
    best = ruckig_through_via(*pts, *lim, via_velocity=v) if v != 0.0 else stop
    return replace(best, solve_time=time.perf_counter() - t_start)


def _crossing_time(sg: Segment, x: float) -> float:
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
    t = _crossing_time(r._segments[0], pts[1])
    _, v, a = r.evaluate([t], order=2)[:, 0]  # within the limits but for roundoff (a cruise)
    v, a = (float(np.clip(x, -m, m)) for x, m in ((v, lim[0]), (a, lim[1])))
    return replace(r, via_time=t, via_velocity=v, via_acceleration=a)


def _turning_point(pts, lim) -> JerkResult:
    """The fastest motion that turns at the via point (v = 0 there): its acceleration searched
    over [-a_lim, 0] for a maximum at the via point, [0, a_lim] for a minimum, with
    ``a_lim = min(a_max, sqrt(2 j_max v_max))`` (beyond, the velocity would pass v_max)."""
    v_max, a_max, j_max = lim
    legs = _Legs(pts, lim)
    a_lim = min(a_max, math.sqrt(2.0 * j_max * v_max) * (1 - _EDGE))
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
    ``calculate()`` calls each), ~1 ms a case. ``tests/test_ruckig.py`` compares it with an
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


#: The ``ruckig`` baselines by name: what is free at the via point.
VARIANTS: dict[str, Callable[..., JerkResult]] = {
    "ruckig": ruckig_free_via, "ruckig_velocity": ruckig_best_via, "ruckig_stop": ruckig_through_via}


def _run(solve, case: BaselineCase) -> BaselineResult:
    """A ruckig variant on a case: extras ``solve_time`` (if ok), ``via_velocity`` and
    ``via_acceleration`` (with a via point)."""
    j_max = np.inf if np.isnan(case.j_max) else case.j_max
    via = case.via if case.has_via else case.final
    r = solve(case.q0, via, case.final, case.v_max, case.a_max, j_max)
    extras = {"solve_time": r.solve_time} if r.ok else {}
    if case.has_via:
        extras.update(via_velocity=r.via_velocity, via_acceleration=r.via_acceleration)
    if not r.ok:
        return BaselineResult(status=str(r.status), solve_time=r.solve_time, extras=extras)
    return BaselineResult(r.duration, "ok", r.solve_time, r.via_time if case.has_via else np.nan,
                          extras, profile=r.evaluate)


def run_ruckig(case: BaselineCase) -> BaselineResult:
    """The ``ruckig`` baseline: the via state (velocity and acceleration) free."""
    return _run(ruckig_free_via, case)


def run_ruckig_velocity(case: BaselineCase) -> BaselineResult:
    """The ``ruckig_velocity`` baseline: the via velocity free, the acceleration 0."""
    return _run(ruckig_best_via, case)


def run_ruckig_stop(case: BaselineCase) -> BaselineResult:
    """The ``ruckig_stop`` baseline: a stop at the via point."""
    return _run(ruckig_through_via, case)
