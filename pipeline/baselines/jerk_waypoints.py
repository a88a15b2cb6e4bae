"""ruckig through k via points: the via states that minimize the total time, and the three
ruckig baselines (:data:`WAYPOINT_VARIANTS`) for any number of via points.

The motion is ``k + 1`` time-optimal ruckig legs between consecutive waypoints, at rest at both
ends, joined at a state ``x_j = (v_j, a_j)`` at each via point
(:func:`~pipeline.baselines.jerk.ruckig_through_waypoints`). Its duration is a chain,
``T(x) = sum_i T_i(x_(i-1), x_i)`` (``x_0``, ``x_(k+1)`` at rest), each leg depending on its two
end states only. ``k = 1`` is :mod:`pipeline.baselines.jerk`'s searches, unchanged (the via state
there is exactly optimal). For ``k > 1`` (docs/model.md, "13.x Baselines through k via points"):

1. **Box coordinates.** ``a_j = a_lim y_j``, ``v_j = (v_max - a_j^2 / (2 j_max)) z_j``,
   ``(z_j, y_j)`` in ``[-1, 1]^2`` (``a_lim = min(a_max, sqrt(2 j_max v_max))``): every point of
   the box is a state that keeps the limits, and every such state is in it.
2. **A family, solved exactly by dynamic programming.** Per via point two directions ``d_j``:
   the 1-via optimum of its own triple (neighbours at rest:
   :func:`~pipeline.baselines.jerk.ruckig_free_via` or
   :func:`~pipeline.baselines.jerk.ruckig_best_via`), and the state where the rest-to-rest
   motion over its monotone run of waypoints (between turning via points) crosses it (a whole
   monotone chain is then passed by the exact optimum, as for ``k = 1``). The states
   ``lambda d_j``, :data:`LAMBDAS` values of ``lambda`` in [0, 1], are searched jointly over
   the chain by dynamic programming (``lambda = 0`` everywhere is the stop at each waypoint, so
   the result is never slower than it).
3. **A pattern search** (bounded, derivative free: ``T`` has cusps and jumps, where scipy's
   bounded Powell stopped up to 14 % above the optimum) from the better of this and (free
   variant) the velocity-only result, in the box: per via point the 8 (velocity only: 2)
   compass and diagonal moves of one step, each costing the two legs it changes, a move that
   improves repeated at twice its length; the step halves from :data:`STEP0` to
   :data:`STEP_MIN` when no move improves. Only improvements are taken.

On 30 random chains (k = 2, 3, 5) the result was within 1.1e-4 of an independent 6-start
Nelder-Mead over all 2k via coordinates, and up to 1.4 % below it; ~20 ms a case at k = 2 and
~60 ms at k = 5 (~5,000 legs of ~10 us).

The velocity-only variant (``ruckig_velocity``) searches ``z`` with ``a = 0``; the free one
(``ruckig``) also starts from the velocity-only result, so it is never slower than it. With
``j_max = inf`` only the velocities matter (as for ``k = 1``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .case import BaselineCase
from .jerk import (
    EDGE,
    JerkResult,
    Legs,
    crossing_time,
    ruckig_best_via,
    ruckig_free_via,
    ruckig_through_via,
    ruckig_through_waypoints,
    segment_pieces,
)
from .result import BaselineResult, piece_knots
from .waypoints import waypoints

__all__ = ["LAMBDAS", "STEP0", "STEP_MIN", "programme", "pattern", "total", "ruckig_free_waypoints",
           "ruckig_velocity_waypoints", "WAYPOINT_VARIANTS", "run_ruckig", "run_ruckig_velocity",
           "run_ruckig_stop"]

#: Values of lambda in [0, 1] per via point in the dynamic programme (step 2).
LAMBDAS = 11
#: First and last step of the pattern search, in box units (step 3).
STEP0, STEP_MIN = 0.25, 1e-6
_MOVES = {1: np.array([[1.0], [-1.0]]),
          2: np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]], float)}


class _Box:
    """States of the box coordinates (step 1) and leg durations between them: the interface
    :func:`programme` and :func:`pattern` search over (``dims``, ``rest``, ``state(j, x)``,
    ``leg(i, s0, s1)``; also a multi-DOF chain's, :mod:`pipeline.baselines.jerk_joints`)."""

    rest = (0.0, 0.0)

    def __init__(self, pts, lim, dims):
        v_max, a_max, j_max = lim
        self.pts, self.lim, self.dims, self.legs = pts, lim, dims, Legs(pts, lim)
        self.a_lim = min(a_max, math.sqrt(2.0 * j_max * v_max) * (1 - EDGE)) if dims == 2 else 0.0

    def state(self, j, x) -> tuple[float, float]:
        """``(v, a)`` of box coordinates ``x`` (``(z,)`` or ``(z, y)``) at any via point ``j``."""
        v_max, _, j_max = self.lim
        a = self.a_lim * float(x[1]) if self.dims == 2 else 0.0
        return (v_max - a * a / (2.0 * j_max)) * (1 - EDGE) * float(x[0]), a

    def coordinates(self, v, a) -> np.ndarray:
        """The box coordinates of a state that keeps the limits (inverse of :meth:`state`)."""
        v_max, _, j_max = self.lim
        z = v / ((v_max - a * a / (2.0 * j_max)) * (1 - EDGE))
        x = [z, a / self.a_lim if self.a_lim > 0 else 0.0][: self.dims]
        return np.clip(np.array(x, float), -1.0, 1.0)

    def leg(self, i, s0, s1) -> float:
        """Duration of leg ``i`` (waypoint ``i`` -> ``i + 1``) between states ``s0``, ``s1``."""
        return self.legs.leg(self.pts[i], self.pts[i + 1], s0[0], s0[1], s1[0], s1[1])


def total(box, x) -> float:
    """The chain's duration at box coordinates ``x`` (k, dims)."""
    st = [box.rest, *(box.state(j, row) for j, row in enumerate(x)), box.rest]
    return sum(box.leg(i, st[i], st[i + 1]) for i in range(len(st) - 1))


def programme(box, directions: np.ndarray) -> np.ndarray:
    """Step 2: the best ``lambda_j d_j`` over the chain, ``d_j`` one of via point ``j``'s
    candidate directions (``directions``: (k, c, dims)), exactly over the grid by dynamic
    programming; returns its box coordinates (k, dims)."""
    k, rest = directions.shape[0], box.rest
    lam = np.linspace(0.0, 1.0, LAMBDAS)
    nodes = [np.unique(np.concatenate([g * d for g in lam]).reshape(-1, box.dims), axis=0)
             for d in directions]  # every candidate state of via point j (lambda = 0 once)
    grid = [[box.state(j, x) for x in xs] for j, xs in enumerate(nodes)]
    cost = np.array([box.leg(0, rest, s) for s in grid[0]])
    back = []
    for j in range(1, k):
        step = np.array([[cost[h] + box.leg(j, grid[j - 1][h], s) for h in range(len(grid[j - 1]))]
                         for s in grid[j]])
        back.append(np.argmin(step, axis=1))
        cost = step[np.arange(len(grid[j])), back[-1]]
    cost = cost + np.array([box.leg(k, s, rest) for s in grid[-1]])
    g = [int(np.argmin(cost))]
    for b in reversed(back):
        g.append(int(b[g[-1]]))
    return np.array([nodes[j][i] for j, i in enumerate(g[::-1])])


def pattern(box, x: np.ndarray) -> np.ndarray:
    """Step 3: the pattern search from box coordinates ``x`` (k, dims); only improvements.
    (Moving two consecutive via states alike as well found nothing better on 30 random
    chains, at twice the cost.)"""
    k, x = x.shape[0], x.copy()
    states = [box.rest, *(box.state(j, row) for j, row in enumerate(x)), box.rest]
    legs = np.array([box.leg(i, states[i], states[i + 1]) for i in range(k + 1)])
    step = STEP0
    while step >= STEP_MIN:
        improved = False
        for j in range(k):  # via point j: legs j and j + 1 change
            for move in _MOVES[box.dims]:
                h = step
                while True:  # a move that improves is repeated at twice its length
                    y = np.clip(x[j] + h * move, -1.0, 1.0)
                    s = box.state(j, y)
                    new = (box.leg(j, states[j], s), box.leg(j + 1, s, states[j + 2]))
                    if not new[0] + new[1] < (legs[j] + legs[j + 1]) * (1 - 1e-15):
                        break
                    x[j], states[j + 1], legs[j: j + 2] = y, s, new
                    improved, h = True, 2.0 * h
        if not improved:
            step /= 2.0
    return x


def _run_directions(box: _Box, triples: np.ndarray) -> np.ndarray:
    """The states of the rest-to-rest motions over each monotone run of waypoints (between
    the ends and the via points where the motion turns), read where they cross the via points
    inside the run (every motion through the run's waypoints is a motion over the run: for
    ``k = 1`` this is the exact optimum); at a turning via point its triple's state."""
    pts = box.pts
    turns = [j for j in range(1, len(pts) - 1) if (pts[j] - pts[j - 1]) * (pts[j + 1] - pts[j]) < 0]
    out = triples.copy()
    for lo, hi in zip([0, *turns], [*turns, len(pts) - 1], strict=True):
        if hi - lo < 2:
            continue
        r = ruckig_through_via(pts[lo], pts[hi], pts[hi], *box.lim)
        if not r.ok:
            continue
        t = [crossing_time(r._segments[0], pts[j]) for j in range(lo + 1, hi)]
        _, v, a = r.evaluate(t, order=2)
        for j, vj, aj in zip(range(lo + 1, hi), v, a, strict=True):
            aj = float(np.clip(aj, -box.a_lim, box.a_lim)) if box.dims == 2 else 0.0
            out[j - 1] = box.coordinates(float(vj), aj)
    return out


def _search(pts, lim, dims, one_via, start=None) -> JerkResult:
    """Steps 2-3 for ``k > 1`` via points: ``one_via`` gives each triple's direction, the
    monotone runs another (:func:`_run_directions`); ``start`` (a :class:`JerkResult`) is one
    more starting point of the pattern search."""
    box = _Box(pts, lim, dims)
    triples = []
    for j in range(1, len(pts) - 1):
        r = one_via(pts[j - 1], pts[j], pts[j + 1], *lim)
        triples.append(box.coordinates(r.via_velocity, r.via_acceleration) if r.ok
                       else np.zeros(dims))
    triples = np.array(triples)
    starts = [programme(box, np.stack([triples, _run_directions(box, triples)], axis=1))]
    if start is not None and start.ok:
        starts.append(np.array([box.coordinates(v, a) for v, a in
                                zip(start.via_velocities, start.via_accelerations, strict=True)]))
    # from the better start only: from both, 45 random chains came out at most 5e-6 shorter
    x = pattern(box, min(starts, key=lambda x: total(box, x)))
    v, a = zip(*(box.state(j, row) for j, row in enumerate(x)), strict=True)
    return ruckig_through_waypoints(pts, *lim, v, a)


def _prepared(positions, v_max, a_max, j_max):
    """``(stop, pts, lim)``: the stop at every waypoint (it validates the input) and floats."""
    stop = ruckig_through_waypoints(positions, v_max, a_max, j_max)
    if not stop.ok:
        return stop, None, None
    return stop, [float(x) for x in positions], [float(v_max), float(a_max), float(j_max)]


def _better(t_start, *results) -> JerkResult:
    best = min((r for r in results if r is not None and r.ok), key=lambda r: r.duration)
    return replace(best, solve_time=time.perf_counter() - t_start)


def ruckig_velocity_waypoints(positions, v_max, a_max, j_max) -> JerkResult:
    """Time-optimal jerk-limited motion through ``positions`` with the via velocities searched
    and zero accelerations there (the ``ruckig_velocity`` baseline); ``k = 1`` is
    :func:`~pipeline.baselines.jerk.ruckig_best_via`. Never slower than a stop at each."""
    if len(positions) == 3:
        return ruckig_best_via(*positions, v_max, a_max, j_max)
    t_start = time.perf_counter()
    stop, pts, lim = _prepared(positions, v_max, a_max, j_max)
    if not stop.ok or len(pts) == 2:
        return stop
    return _better(t_start, stop, _search(pts, lim, 1, ruckig_best_via))


def ruckig_free_waypoints(positions, v_max, a_max, j_max) -> JerkResult:
    """Time-optimal jerk-limited motion through ``positions`` with velocity and acceleration
    at every via point searched (the ``ruckig`` baseline); ``k = 1`` is
    :func:`~pipeline.baselines.jerk.ruckig_free_via`. Never slower than the velocity-only
    search nor than a stop at each waypoint; ~20 ms a case at k = 2, ~60 ms at k = 5 (docs/model.md,
    "13.x Baselines through k via points")."""
    if len(positions) == 3:
        return ruckig_free_via(*positions, v_max, a_max, j_max)
    t_start = time.perf_counter()
    velocity = ruckig_velocity_waypoints(positions, v_max, a_max, j_max)
    if not velocity.ok or len(positions) == 2 or math.isinf(float(j_max)):
        return velocity
    pts, lim = [float(x) for x in positions], [float(v_max), float(a_max), float(j_max)]
    return _better(t_start, velocity, _search(pts, lim, 2, ruckig_free_via, start=velocity))


def _stop_waypoints(positions, v_max, a_max, j_max) -> JerkResult:
    if len(positions) == 3:  # one via point: exactly the 1-via call
        return ruckig_through_via(*positions, v_max, a_max, j_max)
    return ruckig_through_waypoints(positions, v_max, a_max, j_max)


#: The ``ruckig`` baselines by name: what is free at the via points (any k).
WAYPOINT_VARIANTS: dict[str, Callable[..., JerkResult]] = {
    "ruckig": ruckig_free_waypoints, "ruckig_velocity": ruckig_velocity_waypoints,
    "ruckig_stop": _stop_waypoints}


def _run(solve, case: BaselineCase) -> BaselineResult:
    """A ruckig variant on a case: extras ``solve_time`` (if ok), ``via_velocity`` and
    ``via_acceleration`` (one via point; several: per via point in the recording only)."""
    j_max = np.inf if np.isnan(case.j_max) else case.j_max
    _, pts = waypoints(case)
    one = pts.size == 3  # one via point (given in [inputs] or as a list of one)
    if pts.size == 2:  # point to point: the via point is the final one (as before issue 13)
        pts = np.array([case.q0, case.final, case.final])
    r = solve(list(pts), case.v_max, case.a_max, j_max)
    extras = {"solve_time": r.solve_time} if r.ok else {}
    if one:
        extras.update(via_velocity=r.via_velocity, via_acceleration=r.via_acceleration)
    if not r.ok:
        return BaselineResult(status=str(r.status), solve_time=r.solve_time, extras=extras)
    return BaselineResult(r.duration, "ok", r.solve_time, r.via_time if one else np.nan,
                          extras, profile=r.evaluate, **piece_knots(*segment_pieces(r._segments)))


def run_ruckig(case: BaselineCase) -> BaselineResult:
    """The ``ruckig`` baseline: the via states (velocity and acceleration) free."""
    return _run(ruckig_free_waypoints, case)


def run_ruckig_velocity(case: BaselineCase) -> BaselineResult:
    """The ``ruckig_velocity`` baseline: the via velocities free, the accelerations 0."""
    return _run(ruckig_velocity_waypoints, case)


def run_ruckig_stop(case: BaselineCase) -> BaselineResult:
    """The ``ruckig_stop`` baseline: a stop at every via point."""
    return _run(_stop_waypoints, case)
