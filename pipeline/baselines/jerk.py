"""Jerk-limited time-optimal motion through the via point with ruckig (0.19.4, local solver).

The motion is two ruckig trajectories, q0 -> via and via -> final, from and to rest at the ends,
with velocity ``via_velocity`` and zero acceleration at the via point (two ``calculate()``
calls). :func:`ruckig_through_via` takes that velocity as given (default 0: **the via point is a
stop**); :func:`ruckig_best_via` searches it over ``[-v_max, v_max]`` (a grid, then a
golden-section refinement of the best cell), which is what a user passing the via point without
stopping gets. ruckig's own ``intermediate_positions`` would do this search but sends the
problem to a remote service: it is never used here. With ``j_max = inf`` (accepted by
ruckig) the result is the acceleration-limited optimum, i.e. the sum of the two rest-to-rest
times of :func:`pipeline.baselines.optimum.rest_to_rest_time`. 30 -> 180 -> 120 under |v| <= 200,
|a| <= 500: 1.84282 s with jerk unlimited, 2.0500 s with |j| <= 5000; a few microseconds a call.
As the ``ruckig`` baseline (:func:`run_ruckig`) it is :func:`ruckig_best_via` (point to point: the
via point is the final one).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .case import BaselineCase
from .result import BaselineResult

__all__ = ["JerkResult", "ruckig_through_via", "ruckig_best_via", "run_ruckig"]


@dataclass(frozen=True)
class _Segment:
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
    """Result of :func:`ruckig_through_via` (times in s).

    Attributes
    ----------
    duration : float
        Sum of the two segments' durations; nan unless ``status == "ok"``.
    status : str
        ``"ok"``, a ruckig result name (e.g. ``"ErrorInvalidInput"``) or ``"error: <msg>"``.
    solve_time : float
        Wall time of the two ``calculate()`` calls.
    via_time : float
        Time at the via point (= the first segment's duration; the motion stops there).
    peak_velocity, peak_acceleration : float
        Largest |v|, |a| of the motion (exact: phase boundaries and in-phase extrema).
    peak_jerk : float
        Largest |jerk| over phases of nonzero duration; ``inf`` when ``j_max = inf`` (the
        acceleration then jumps: its jerk is a Dirac impulse).
    """

    duration: float
    status: str
    solve_time: float
    via_time: float = np.nan
    peak_velocity: float = np.nan
    peak_acceleration: float = np.nan
    peak_jerk: float = np.nan
    via_velocity: float = 0.0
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
    return _Segment(float(t0), np.array(prof.t, dtype=float), np.array(prof.p, dtype=float),
                    np.array(prof.v, dtype=float), np.array(prof.a, dtype=float),
                    np.array(prof.j, dtype=float))


def _peaks(segments, j_max):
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


def ruckig_through_via(q0, via, final, v_max, a_max, j_max, via_velocity=0.0) -> JerkResult:
    """Time-optimal jerk-limited motion q0 -> via -> final, at rest at both ends and with
    velocity ``via_velocity`` (default 0: a stop) and zero acceleration at the via point.

    Parameters
    ----------
    q0, via, final : float
        Start, via and final positions.
    v_max, a_max : float
        Positive velocity and acceleration limits.
    j_max : float
        Positive jerk limit; ``inf`` gives the acceleration-limited optimum.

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
        v_via = float(via_velocity)
    except (TypeError, ValueError) as e:
        return fail(f"error: {e}")
    if not all(math.isfinite(x) for x in pts):
        return fail(f"error: positions must be finite (got {pts})")
    for name, x in zip(("v_max", "a_max", "j_max"), lim, strict=True):
        if not x > 0:
            return fail(f"error: {name} must be > 0 (got {x})")
    try:
        from ruckig import InputParameter, Result, Ruckig, Trajectory

        otg = Ruckig(1)
        inp = InputParameter(1)
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim[0]], [lim[1]], [lim[2]]
        segments, t0 = [], 0.0
        solve = 0.0
        for a, b, va, vb in ((pts[0], pts[1], 0.0, v_via), (pts[1], pts[2], v_via, 0.0)):
            inp.current_position, inp.current_velocity, inp.current_acceleration = [a], [va], [0.0]
            inp.target_position, inp.target_velocity, inp.target_acceleration = [b], [vb], [0.0]
            traj = Trajectory(1)
            tic = time.perf_counter()
            res = otg.calculate(inp, traj)
            solve += time.perf_counter() - tic
            if res not in (Result.Working, Result.Finished):
                return fail(res.name)
            segments.append(_segment_from(traj, t0))
            t0 += float(traj.duration)
    except Exception as e:  # RuckigError and friends: first informative line
        lines = [x for x in str(e).splitlines() if x.strip() and not x.startswith("inp.")]
        return fail(f"error: {type(e).__name__}: {lines[-1] if lines else ''}".rstrip(": "))
    pv, pa, pj = _peaks(segments, lim[2])
    return JerkResult(t0, "ok", solve, segments[0].duration, pv, pa, pj, v_via,
                      _segments=tuple(segments))


def ruckig_best_via(q0, via, final, v_max, a_max, j_max, grid: int = 41,
                    refine: int = 40) -> JerkResult:
    """:func:`ruckig_through_via` with the via velocity that minimizes the total duration.

    The duration is evaluated on ``grid`` velocities in ``[-v_max, v_max]`` (0 included), then
    the best cell is refined by golden-section search (``refine`` steps); each evaluation is two
    ``calculate()`` calls (a few microseconds). Never worse than the stop at the via point.
    """
    t_start = time.perf_counter()
    stop = ruckig_through_via(q0, via, final, v_max, a_max, j_max)
    if stop.status != "ok":
        return stop

    def total(v):
        r = ruckig_through_via(q0, via, final, v_max, a_max, j_max, via_velocity=v)
        return (r.duration if r.status == "ok" else math.inf), r

    vs = np.linspace(-float(v_max), float(v_max), grid)
    results = [total(v) for v in vs]
    k = int(np.argmin([d for d, _ in results]))
    best = min((stop, *(r for _, r in results)), key=lambda r: r.duration if r.ok else math.inf)
    lo, hi = vs[max(k - 1, 0)], vs[min(k + 1, grid - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    (fc, rc), (fd, rd) = total(c), total(d)
    for _ in range(refine):
        if fc <= fd:
            hi, d, fd, rd = d, c, fc, rc
            c = hi - g * (hi - lo)
            fc, rc = total(c)
        else:
            lo, c, fc, rc = c, d, fd, rd
            d = lo + g * (hi - lo)
            fd, rd = total(d)
        for r in (rc, rd):
            if r.ok and r.duration < best.duration:
                best = r
    return replace(best, solve_time=time.perf_counter() - t_start)


def run_ruckig(case: BaselineCase) -> BaselineResult:
    """The ``ruckig`` baseline: the best via velocity; extras ``solve_time`` (if ok) and
    ``via_velocity`` (with a via point)."""
    j_max = np.inf if np.isnan(case.j_max) else case.j_max
    via = case.via if case.has_via else case.final
    r = ruckig_best_via(case.q0, via, case.final, case.v_max, case.a_max, j_max)
    extras = {"solve_time": r.solve_time} if r.ok else {}
    if case.has_via:
        extras["via_velocity"] = r.via_velocity
    if not r.ok:
        return BaselineResult(status=str(r.status), solve_time=r.solve_time, extras=extras)
    return BaselineResult(r.duration, "ok", r.solve_time, r.via_time if case.has_via else np.nan,
                          extras, profile=r.evaluate)
