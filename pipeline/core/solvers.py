"""Solving for the feedback value ``S_v``: the exact closed form and the article's iteration.

Iteration (9) of the article is the affine fixed-point map

    S_v <- theta_v - r (S_f - S_v),      r = P(t_v; t_s, n, a)  (docs/model.md, eq. 9),

which converges iff ``r < 1``, linearly with rate ``r``, to ``S_v* = (theta_v - r S_f)/(1 - r)``.

Stopping rule (the article states none): iterate until the curve passes the via point,

    |S(t_v) - theta_v| <= max(tol * D, 64 eps max(|theta_v|, |S_f|, |S_v|)),

with ``D`` the shorter nonzero move of ``|theta_v - q0|``, ``|S_f - theta_v|`` (the scale of the
motion, not of the positions: ``q0`` far from 0 must not loosen it) and a float64 rounding floor
on the residual (:func:`stop_threshold`), checked before every step (``S_v0`` itself may already
satisfy it).  ``tol = 0`` instead iterates to the float64 fixed point: until a step leaves ``S_v``
unchanged (that step counts).  Since ``S(t_v) - theta_v = (1 - r)(S_v - S_v*)`` and the error after
``k`` steps is ``r**k |S_v0 - S_v*|``, the number of iterations is predicted by

    k = ceil(log(tol_S / |S_v0 - S_v*|) / log r),    tol_S = threshold / |1 - r|

(:func:`predicted_iterations`).  For ``r >= 1`` the iteration cannot converge (unless ``S_v0`` is
already a solution): it is run for ``divergence_steps`` steps to record the growth and stopped
with status ``"diverged"``; the closed form still gives the exact solution when ``r > 1``.
``r == 1`` (to 8 ulps) with ``theta_v != S_f`` has no solution (:class:`InfeasibleError`).

Every ``exact`` or ``converged`` solution is then checked: its trajectory must pass ``q0``, the via
point and ``S_f`` to ``PASS_TOL * max(|q0|, |theta_v|, |S_f|)`` (the via point, after the
iteration, to that plus ``tol * D``), else its status is ``"inaccurate"`` and
``miss`` and ``allowed`` say by how much (``docs/model.md``, "Numerical domain").  An empty
term (``theta_v == S_f``: ``S_v* = S_f``; or ``S_v* == q0``) has ``zeta = +inf`` in both solvers,
whatever rounding the iterate carries.

A ``time_unit`` ``u`` (seconds per model time unit; 1, the article's seconds, by default) solves
the model in ``tau = t / u`` (docs/model.md, "15. Time scale"): the domain and the shape rules see
``t_v / u``, ``t_s / u``; ``S_v``, ``r``, ``zeta`` are the model's; profiles at times ``t`` are
``S(t / u)`` with the ``k``-th derivative divided by ``u**k``, and metrics come back in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from . import model
from .domain import (
    INPUTS,
    PASS_TOL,
    RATE_ROUNDING,
    SINGULAR_RATE,
    VIA_INPUTS,
    DomainError,
    InfeasibleError,
    check_batch,
    check_point_to_point,
    check_time_unit,
    check_via,
    model_times,
    via_columns,
)
from .metrics import METRICS, MULTI_METRICS, multi_via_metrics, step_metrics
from .sampling import joint_trajectory, sample_frame, sampled
from .shapes import term_shape, via_shapes

__all__ = [
    "METHODS",
    "STATUSES",
    "Solution",
    "BatchSolution",
    "solve",
    "solve_batch",
    "predicted_iterations",
    "stop_threshold",
    "pass_tolerance",
    "metrics_in_seconds",
    "PASS_TOL",
]

METHODS = ("closed-form", "fixed-point")
STATUSES = ("exact", "converged", "inaccurate", "diverged", "max-iter", "infeasible")
TRACE_COLUMNS = ("i", "S_v", "zeta", "zeta_v", "residual")
_EPS = np.finfo(float).eps
#: The stopping rule's floor, relative to the positions the residual combines: its rounding is a
#: few ulps of |S_v|, and a bound of only a few ulps stalls the iteration (Fig. 4: 7 extra steps)
_RESIDUAL_FLOOR = 64 * _EPS
#: How each metric scales with the time unit ``u``: times by ``u``, the ``k``-th derivative (its
#: peaks and jumps) by ``u**-k``, ``jerk_cost`` (the integral of j^2 dt) by ``u**-5``; positions,
#: ``continuity`` and ``sign_changes`` not at all.
_TIME_POWER = {name: 1 if name.startswith("t_") else -5 if name == "jerk_cost"
               else -1 if name.startswith(("v_", "dv_"))
               else -2 if name.startswith(("a_", "da_"))
               else -3 if name.startswith(("j_", "jerk_", "dj_")) else 0
               for name in (*METRICS, *MULTI_METRICS)}


def metrics_in_seconds(out: dict, time_unit) -> dict:
    """Metrics measured in model time (``(N,)`` or ``(N, k)`` arrays) in seconds, in place: times
    multiplied by the time unit ``u`` (``(N,)``), the ``k``-th derivative divided by ``u**k``
    (exact for a power of two, so a unit of 1 changes no bit)."""
    for name, power in _TIME_POWER.items():
        if power and name in out:
            v = out[name]
            u = time_unit.reshape((-1,) + (1,) * (np.ndim(v) - 1))
            out[name] = v * u if power > 0 else v / u ** -power
    return out


def stop_threshold(tol, q0, via, final, S_v):
    """The stopping rule's bound on ``|S(t_v) - via|``: ``max(tol D, 64 eps max(|via|, |S_f|, |S_v|))``.

    ``D`` is the shorter nonzero move of ``|via - q0|``, ``|final - via|`` (0 if both are 0).
    ``via`` and ``S_v`` of shape ``(N, k)`` are ``k`` via points: ``D`` is the shortest nonzero
    move between consecutive waypoints, the maxima run over every via point and feedback value.
    """
    out = _threshold(*_threshold_parts(tol, q0, via, final), S_v)
    return out[()] if out.ndim == 0 else out


def _threshold_parts(tol, q0, via, final):
    """The parts of :func:`stop_threshold` that do not change along the iteration: ``tol D`` and
    ``max(|via|, |S_f|)``."""
    via, final = np.asarray(via, float), np.asarray(final, float)
    top = np.abs(via)
    if via.ndim == 2:
        top = top.max(axis=1)
    return tol * _motion(q0, via, final), np.maximum(top, np.abs(final))


def _threshold(moved, top, S_v):
    """:func:`stop_threshold` from its constant parts (:func:`_threshold_parts`) and ``S_v``."""
    top_S = np.abs(np.asarray(S_v, float))
    if top_S.ndim == 2:
        top_S = top_S.max(axis=1)
    return np.maximum(moved, _RESIDUAL_FLOOR * np.maximum(top, top_S))


def _motion(q0, via, final):
    """The shorter nonzero move of ``|via - q0|``, ``|final - via|`` (0 if both are 0); for
    ``via`` of shape ``(N, k)`` the shortest nonzero move between consecutive waypoints."""
    q0, via, final = (np.asarray(x, float) for x in (q0, via, final))
    if via.ndim == 2:
        path = np.concatenate([q0[:, None], via, final[:, None]], axis=1)
        moves = np.abs(np.diff(path, axis=1)).T
    else:
        moves = np.abs(np.stack(np.broadcast_arrays(via - q0, final - via)))
    D = np.where(moves > 0, moves, np.inf).min(axis=0)
    return np.where(np.isfinite(D), D, 0.0)


def predicted_iterations(r, S_v0, S_v_star, threshold):
    """Iterations the stopping rule needs: ``ceil(log(tol_S/|S_v0 - S_v*|)/log r)``, >= 0.

    ``tol_S = threshold / |1 - r|`` with ``threshold`` from :func:`stop_threshold` (at ``S_v*``);
    ``inf`` for ``r >= 1`` unless ``S_v0`` already solves.
    """
    r, e0 = np.asarray(r, float), np.abs(np.asarray(S_v0, float) - np.asarray(S_v_star, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        tol_S = np.asarray(threshold, float) / np.abs(1.0 - r)
        k = np.ceil(np.log(tol_S / e0) / np.log(r))
    k = np.where(e0 <= tol_S, 0.0, np.where(r < 1, np.maximum(k, 0.0), np.inf))
    return k[()] if k.ndim == 0 else k


@dataclass(frozen=True)
class BatchSolution:
    """Solutions of ``N`` cases (arrays of shape ``(N,)``); ``traces[k]`` is None or a DataFrame.

    With ``k`` via points (via inputs of shape ``(N, k)``) ``S_v``, ``zeta_v`` and ``r`` have shape
    ``(N, k)``: one feedback value, via term and rate per via point (docs/model.md, "13. Several
    via points").

    ``miss`` is ``|S(t) - waypoint|`` at the waypoint (``q0``, the via point, ``S_f``) furthest
    beyond its tolerance ``allowed`` (NaN where there is no trajectory, inf where it is not
    finite; at the via point plus ``4 eps |S_v - S_f|``, what the rounding of ``r`` leaves);
    ``status`` is ``"inaccurate"`` where ``miss > allowed``.

    ``inputs`` are the times as given (seconds); with a ``time_unit`` (``inputs["time_unit"]``,
    ``(N,)``) the model runs in ``tau = t / u`` (:attr:`model_inputs`), and :meth:`profiles` and
    :meth:`metrics` are in seconds again.
    """

    inputs: dict
    S_v: np.ndarray
    zeta: np.ndarray
    zeta_v: np.ndarray
    r: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    traces: list
    predicted: np.ndarray
    miss: np.ndarray
    allowed: np.ndarray

    @property
    def k(self) -> int:
        """Via points per case (1 for one via point or point to point)."""
        return via_columns(self.inputs)["via"].shape[1]

    @property
    def multi(self) -> bool:
        """Were the via inputs given per via point, as ``(N, k)``?"""
        return np.ndim(self.inputs["via"]) == 2

    @property
    def is_via(self) -> np.ndarray:
        return ~np.isnan(via_columns(self.inputs)["via"][:, 0])

    @property
    def time_unit(self) -> np.ndarray:
        """Seconds per model time unit of every case, ``(N,)`` (ones unless given)."""
        return self.inputs.get("time_unit", np.ones(self.status.shape))

    @property
    def model_inputs(self) -> dict:
        """The inputs with ``t_v / u``, ``t_s / u``: what the model is solved with."""
        return model_times(self.inputs)

    def subset(self, mask) -> BatchSolution:
        """The cases selected by a boolean mask or an index array (profiles only need these)."""
        return replace(self, inputs={k: v[mask] for k, v in self.inputs.items()},
                       S_v=self.S_v[mask], zeta=self.zeta[mask], zeta_v=self.zeta_v[mask],
                       r=self.r[mask], iterations=self.iterations[mask],
                       status=self.status[mask], predicted=self.predicted[mask],
                       miss=self.miss[mask], allowed=self.allowed[mask],
                       traces=[t for t, keep in zip(self.traces, _as_mask(mask, len(self.traces)),
                                                    strict=True) if keep])

    def profiles(self, t, side: str = "left", order: int = 3, compiled: bool = False):
        """Profiles of all cases on times ``t`` of shape ``(N, M)``: ``(order + 1, N, M)``.

        The signature fits :func:`pipeline.core.metrics.trajectory_metrics`.  With a time unit ``u``:
        ``S(t / u)`` and its derivatives divided by ``u**k`` (:func:`pipeline.core.model.time_scaled`).
        ``compiled`` (left limits, ``order`` 3 or 5): the same numbers to ~1e-14 relative from
        the compiled kernel (:func:`pipeline.core.kernels.step_profiles`), ~9x faster (recordings).
        """
        if compiled and side == "left" and order in (3, 5):
            from . import kernels  # numba: kept out of ``python -m pipeline --help``

            def run(p, S_v, tau, order, side):
                return kernels.step_profiles(self.terms(), tau, order)
        else:
            run = _profiles
        if "time_unit" not in self.inputs:
            return run(self.inputs, self.S_v, t, order, side)
        u = self.inputs["time_unit"][:, None]
        tau = np.asarray(t, float) / u
        return model.time_scaled(run(self.model_inputs, self.S_v, tau, order, side), u)

    def terms(self):
        """The trajectories as sums of held unit steps (:func:`pipeline.core.model.via_point_terms`;
        :func:`pipeline.core.model.via_points_terms` for ``k`` via points), in model time ``t / u``;
        a point-to-point case (``via`` NaN) has an empty via term whatever its ``t_v``."""
        p = self.model_inputs
        t_v = np.where(np.isnan(p["via"]), np.nan, p["t_v"])
        if not self.multi:
            return model.via_point_terms(p["q0"], self.S_v, p["final"], t_v, p["t_s"], p["n"],
                                         p["a"], p["n_v"], p["a_v"])
        return model.via_points_terms(p["q0"], self.S_v, p["final"], t_v, p["t_s"], p["n"],
                                      p["a"], p["n_v"], p["a_v"])

    def metrics(self, samples: int = 501, refine: int = 40, targets=None) -> dict:
        """Every :data:`pipeline.core.metrics.METRICS` of every case, by the compiled kernel
        (:func:`pipeline.core.metrics.step_metrics`; docs/model.md, "10. Metrics"); for via inputs
        given per via point, :data:`pipeline.core.metrics.MULTI_METRICS`
        (:func:`pipeline.core.metrics.multi_via_metrics`).  The kernel measures in model time; with a
        time unit ``u`` times come back multiplied by ``u``, derivatives divided by ``u**k``.
        ``targets``: only the extrema these metrics need (the others NaN; None: all)."""
        p = self.model_inputs
        run = multi_via_metrics if self.multi else step_metrics
        t_v = np.where(np.isnan(p["via"]), np.nan, p["t_v"])  # point to point: one side
        out = run(self.terms(), t_v, p["t_s"], p["q0"], p["via"], p["final"],
                  samples=samples, refine=refine, targets=targets)
        if "time_unit" not in p:
            return out
        return metrics_in_seconds(out, p["time_unit"])

    def messages(self) -> np.ndarray:
        """One line per case saying why it has no good solution ("" for the others)."""
        out = np.full(self.status.shape, "", dtype=object)
        if self.multi:
            out[self.status == "infeasible"] = ("a rate r_j = 1 with a nonzero right-hand side: no "
                                                "trajectory through the via points")
        else:
            out[self.status == "infeasible"] = "r = 1 and via != final: no trajectory through the via point"
        r = self.r.max(axis=1) if self.multi else self.r
        for k in np.flatnonzero(self.status == "inaccurate"):
            out[k] = (f"inaccurate: the trajectory misses a waypoint by {self.miss[k]:.3g} "
                      f"(allowed {self.allowed[k]:.3g}; {'max r' if self.multi else 'r'} = {r[k]:.6g})")
        return out


def pass_tolerance(p: dict, k=slice(None)):
    """How close a solution must pass its waypoints: ``PASS_TOL * max(|q0|, |via|, |final|)``
    (every via point's, for via inputs of shape ``(N, k)``)."""
    via = np.abs(np.asarray(p["via"], float))
    with np.errstate(invalid="ignore"):
        top = np.fmax.reduce(via, axis=1)[k] if via.ndim == 2 else via[k]
        W = np.fmax(np.fmax(np.abs(p["q0"][k]), np.abs(p["final"][k])), top)
    return PASS_TOL * W


def _target(S, final, i):
    """``S_i`` of the triangular system: the feedback value ``i``, ``S_f`` for ``i = k``."""
    return S[:, i] if i < S.shape[1] else final


def _later(S, final, P, j):
    """``sum_(i > j + 1) (S_i - S_(i-1)) P(t_j; T_i)``: what the terms after the next one add at
    ``t_j`` (None for the last via point, so that ``k = 1`` is today's arithmetic)."""
    out = None
    for i in range(j + 2, S.shape[1] + 1):
        term = (_target(S, final, i) - S[:, i - 1]) * P[j][i]
        out = term if out is None else out + term
    return out


def _residuals(S, theta, final, r, P):
    """``S(t_j) - theta_j`` for every via point: ``S_j + r_j (S_(j+1) - S_j) + later_j - theta_j``
    (``k = 1``: ``S_v + r (S_f - S_v) - theta_v``)."""
    if S.shape[1] == 1:  # the same arithmetic as the loop below, without its per-column steps
        return S + r * (final[:, None] - S) - theta
    out = np.empty_like(S)
    for j in range(S.shape[1]):
        x = S[:, j] + r[:, j] * (_target(S, final, j + 1) - S[:, j])
        later = _later(S, final, P, j)
        out[:, j] = (x if later is None else x + later) - theta[:, j]
    return out


def _step(S, theta, final, r, P):
    """One step of the generalized iteration ``S_j <- S_j + (theta_j - S(t_j))`` for all ``j`` at
    once, ``theta_j - r_j (S_(j+1) - S_j) - later_j`` (``k = 1``: eq. 9)."""
    if S.shape[1] == 1:  # as in _residuals
        return theta - r * (final[:, None] - S)
    out = np.empty_like(S)
    for j in range(S.shape[1]):
        x = theta[:, j] - r[:, j] * (_target(S, final, j + 1) - S[:, j])
        later = _later(S, final, P, j)
        out[:, j] = x if later is None else x - later
    return out


def _back_substitute(theta, final, r, P, via):
    """The exact solution of the triangular system (docs/model.md, "13. Several via points"),
    from ``j = k``: ``S_j = (theta'_j - r_j S_(j+1)) / (1 - r_j)``, ``theta'_j = theta_j - later_j``
    (:func:`pipeline.core.model.fixed_point`).  Returns ``(S, singular, level)``: ``singular`` where
    ``|1 - r_j| <= 8 eps`` (a zero diagonal), ``level`` where ``theta'_j = S_(j+1)``, which gives
    ``S_j = S_(j+1)`` exactly (term ``j + 1`` empty; with a zero diagonal the one solution kept)."""
    N, k = theta.shape
    S = np.full((N, k), np.nan)
    singular = np.zeros((N, k), bool)
    level = np.zeros((N, k), bool)
    for j in reversed(range(k)):
        nxt = _target(S, final, j + 1)
        later = _later(S, final, P, j)
        th = theta[:, j] if later is None else theta[:, j] - later
        # r within a few ulps of 1 makes 1 - r pure rounding noise: treated as r = 1
        singular[:, j] = via & (np.abs(1.0 - r[:, j]) <= SINGULAR_RATE)
        level[:, j] = via & (th == nxt)
        S[:, j] = np.where(level[:, j], nxt, np.where(
            singular[:, j], np.nan, model.fixed_point(th, nxt, np.where(singular[:, j], 0.0, r[:, j]))))
    return S, singular, level


def _waypoint_positions(p: dict, w: dict, S: np.ndarray, P: list, via: np.ndarray) -> np.ndarray:
    """``S(t)`` at ``0, t_1, .., t_k, t_s`` (N, k + 2; point to point at ``0, t_s, t_s``) from the
    steps at the waypoints: a term is 0 at t = 0 and 1 from its own time on (exactly: h = 0
    there), a later one ``P(t_j; T_i)`` (``P``, :func:`pipeline.core.model.step_matrix`).  The
    products and sums of :func:`pipeline.core.model.via_points` in its order, so the same bits as
    evaluating the profile there, without evaluating a step again."""
    N, k = S.shape
    q0, final = p["q0"], p["final"]
    cols = []
    for j in range(-1, k + 1):  # t = 0, t_1 .. t_k, t_s
        out, start = None, q0
        for i in range(k + 1):
            stop = S[:, i] if i < k else final
            V = 0.0 if j < 0 else 1.0 if i <= j or j == k else P[j][i]
            term = (stop - start) * V
            out = term if out is None else out + term
            start = stop
        ptp = (final - q0) * (0.0 if j < 0 else 1.0)
        cols.append(np.where(via[:, 0], out, ptp) + q0)
    return np.stack(cols, axis=1)


def _misses(p: dict, S_v, via_slack, P: list, R: list) -> tuple[np.ndarray, np.ndarray]:
    """``|S(t) - waypoint|`` at ``0, t_v, t_s`` (point to point: ``0, t_s``; ``k`` via points:
    ``0, t_1, .., t_k, t_s``) and its tolerance, at the waypoint furthest beyond it:
    ``(miss, allowed)``, miss inf where not finite.

    ``via_slack`` widens the via points' tolerance (the stopping rule's bound); ``P`` are the
    steps at the via times (:func:`pipeline.core.model.step_matrix`, scattered over the cases), ``R``
    bounds on their relative rounding (:func:`pipeline.core.model.rounding_matrix`)."""
    w = via_columns(p)
    S = S_v if S_v.ndim == 2 else S_v[:, None]
    N, k = w["via"].shape
    via = ~np.isnan(w["via"][:, :1])
    one = np.ones((N, 1))
    want = np.concatenate([p["q0"][:, None], np.where(via, w["via"], p["final"][:, None]),
                           p["final"][:, None]], axis=1)
    slack = np.concatenate([0.0 * one, np.repeat(via_slack[:, None], k, axis=1), 0.0 * one], axis=1)
    tol = pass_tolerance(p)[:, None] + slack
    with np.errstate(all="ignore"):  # a non-finite trajectory is a miss, reported as inf
        q = _waypoint_positions(p, w, np.where(via, S, p["q0"][:, None]), P, via)
        miss = np.abs(q - want)
        # r is rounded and the evaluation shares it, so it cannot see the via miss
        # (r_true - r)(S_v - S_f) that this leaves: add a bound, RATE_ROUNDING (measured <= 2.2
        # eps against 50-digit arithmetic) plus the step's own conditioning (model.step_rounding,
        # large near r = 1 with a large ln n); k via points: each later term's rounded step
        # times its length
        for j in range(k):
            error = np.zeros(N)
            for i in range(j + 1, k + 1):
                length = np.abs(_target(S, p["final"], i) - S[:, i - 1])
                error = error + (RATE_ROUNDING + R[j][i] * np.abs(P[j][i])) * length
            miss[:, 1 + j] += np.where(via[:, 0], error, 0.0)
        miss = np.where(np.isfinite(miss), miss, np.inf)
        worst = np.argmax(np.where(tol > 0, miss / tol, np.where(miss > 0, np.inf, 0.0)), axis=1)
    n = np.arange(N)
    return miss[n, worst], tol[n, worst]


def _as_mask(mask, n):
    m = np.zeros(n, bool)
    m[mask] = True
    return m


def _profiles(p: dict, S_v, t, order, side):
    col = {k: np.asarray(v, float)[:, None] for k, v in p.items() if k not in VIA_INPUTS}
    w = via_columns({k: np.asarray(p[k], float) for k in VIA_INPUTS})
    S = np.asarray(S_v, float)
    S = S if S.ndim == 2 else S[:, None]
    via = ~np.isnan(w["via"][:, :1])
    ptp = None
    if not via.all():
        ptp = model.point_to_point(t, col["q0"], col["final"], col["t_s"], col["n"], col["a"], order)
        if not via.any():
            return ptp
    # point-to-point rows get harmless via-term parameters (masked out below)
    k = S.shape[1]
    vp = model.via_points(
        t, col["q0"], [np.where(via, S[:, j:j + 1], col["q0"]) for j in range(k)], col["final"],
        [np.where(via, w["t_v"][:, j:j + 1], 0.5 * col["t_s"]) for j in range(k)], col["t_s"],
        col["n"], col["a"], [np.where(via, w["n_v"][:, j:j + 1], 2.0) for j in range(k)],
        [np.where(via, w["a_v"][:, j:j + 1], 0.0) for j in range(k)], order, side,
    )
    return vp if ptp is None else np.where(via, vp, ptp)


@dataclass(frozen=True)
class Solution:
    """One solved trajectory (from :func:`solve`).

    Attributes
    ----------
    S_v, zeta, zeta_v, r : float
        Feedback value, eq. (10)'s zeta and zeta_v, and the contraction rate (NaN for
        point-to-point except ``zeta``).  With ``k`` via points (sequences given), ``S_v``,
        ``zeta_v`` and ``r`` are arrays of ``k`` and ``via, t_v, n_v, a_v`` tuples.
    iterations : int
        Steps of iteration (9) taken (0 for the closed form).
    status : str
        ``"exact"`` (closed form), ``"converged"``, ``"inaccurate"`` (solved, but the trajectory
        misses a waypoint by more than :func:`pass_tolerance`: ``miss``), ``"diverged"`` or
        ``"max-iter"``.
    trace : pandas.DataFrame or None
        Fixed-point only: columns ``i, S_v, zeta, zeta_v, residual`` (``residual = S(t_v) - via``);
        ``k`` via points: ``i, S_v[j].., zeta, zeta_v[j].., residual[j]..``.
    predicted_iterations : float
        :func:`predicted_iterations` for this case (NaN for the closed form).
    miss, allowed : float
        ``|S(t) - waypoint|`` at the waypoint furthest beyond its tolerance, and that tolerance
        (:class:`BatchSolution`).
    time_unit : float
        Seconds per model time unit: the model runs in ``t / time_unit``; ``t_v``, ``t_s`` and
        the times of :meth:`profile` are seconds.
    """

    q0: float
    via: float | tuple | None
    final: float
    t_v: float | tuple | None
    t_s: float
    n: float
    a: float
    n_v: float | tuple | None
    a_v: float | tuple | None
    method: str
    S_v: float | np.ndarray
    zeta: float
    zeta_v: float | np.ndarray
    r: float | np.ndarray
    iterations: int
    status: str
    trace: pd.DataFrame | None = field(repr=False)
    predicted_iterations: float
    miss: float = math.nan
    allowed: float = math.nan
    time_unit: float = 1.0

    def evaluate(self, t, derivative: int = 0, side: str = "left"):
        """Position (``derivative=0``) or its ``derivative``-th time derivative at times ``t``."""
        return self.profile(t, derivative, side)[derivative]

    def profile(self, t, order: int = 3, side: str = "left"):
        """All derivatives up to ``order`` at times ``t``: shape ``(order + 1,) + t.shape``.

        At a via time the derivatives are the left limits (``side="right"``: the right limits).
        With a time unit ``u``: ``S(t / u)``, the ``k``-th derivative divided by ``u**k``."""
        u = self.time_unit
        if u != 1.0:
            return model.time_scaled(replace(self, time_unit=1.0, t_v=_scaled(self.t_v, u),
                                             t_s=self.t_s / u).profile(np.asarray(t, float) / u,
                                                                       order, side), u)
        t = np.asarray(t, dtype=float)
        if self.via is None:
            return model.point_to_point(t, self.q0, self.final, self.t_s, self.n, self.a, order)
        if isinstance(self.via, tuple):
            return model.via_points(t, self.q0, self.S_v, self.final, self.t_v, self.t_s, self.n,
                                    self.a, self.n_v, self.a_v, order, side)
        return model.via_point(
            t, self.q0, self.S_v, self.final, self.t_v, self.t_s, self.n, self.a, self.n_v,
            self.a_v, order, side,
        )

    def sample(self, rate: float, side: str = "right") -> pd.DataFrame:
        """The trajectory at a control rate (Hz): columns ``t, q, v, a, j`` at ``k / rate`` from 0
        to ``t_s`` and ``t_s`` last (:func:`pipeline.core.sampling.rate_times`), in degrees and
        seconds; at a via time the right limit (what a controller holds from there on)."""
        t, P = sampled(self.t_s, rate, lambda t: self.profile(t, 3, side))
        return sample_frame(t, P, attrs={"units": {"t": "s", "q": "deg", "v": "deg/s",
                                                   "a": "deg/s^2", "j": "deg/s^3"}})

    def to_joint_trajectory(self, rate: float, joint_name: str = "joint", frame_id: str = "",
                            side: str = "right") -> dict:
        """:meth:`sample` as a ``trajectory_msgs/JointTrajectory`` of one joint
        (:func:`pipeline.core.sampling.joint_trajectory`: radians, as ROS has them)."""
        t, P = sampled(self.t_s, rate, lambda t: self.profile(t, 3, side))
        return joint_trajectory(t, P[:, None, :], [joint_name], units="deg", frame_id=frame_id)


def _scaled(t_v, u):
    """Via time(s) in the model's unit: ``t_v / u`` (None point to point, a tuple of ``k``)."""
    if t_v is None:
        return None
    return tuple(t / u for t in t_v) if isinstance(t_v, tuple) else t_v / u


def solve(
    q0, via, final, t_v, t_s, n, a, n_v=None, a_v=None, method="closed-form", tol=1e-12,
    max_iter=100_000, s_v0=None, time_unit=1.0,
) -> Solution:
    """Solve one IOSTV-HF trajectory; ``via=None`` (and ``t_v=None``) for point to point.

    Sequences for ``via`` and ``t_v`` (equal lengths ``k >= 1``, ``0 < t_1 < ... < t_k < t_s``)
    are ``k`` via points, each with its own term: ``n_v`` and ``a_v`` are then one value for all
    or a sequence of ``k``, numbers or the rules ``a_v = "c1"``, ``n_v = a_v = "c2"``
    (:func:`pipeline.core.shapes.via_shapes`; docs/model.md, "13. Several via points").  One via point
    takes the rules too, and the end term ``a = "rest"``, ``n = a = "rest2"``.

    ``time_unit`` (seconds per model time unit, > 0; 1: the article's seconds) solves the model
    in ``tau = t / time_unit``: rules and domain at ``t_v / time_unit``, ``t_s / time_unit``
    (docs/model.md, "15. Time scale"); the solution's times and profiles are seconds.

    Raises :class:`DomainError` outside the validity domain and :class:`InfeasibleError` when
    ``r == 1`` and ``via != final`` (``k`` via points: a zero diagonal ``1 - r_j`` with a nonzero
    right-hand side); a solution that misses its waypoints is returned with status
    ``"inaccurate"``.
    """
    u = check_time_unit(time_unit)
    multi = via is not None and np.ndim(via) == 1
    if isinstance(n, str) or isinstance(a, str):  # the end term's rule, at the model's t_s
        n, a = term_shape(_model_time(t_s, u, "t_s"), n, a, ("a", "t_s", "n"), kind="end")
    if multi:
        if np.ndim(t_v) != 1 or len(t_v) != len(via) or not len(via):
            raise DomainError("t_v", t_v, f"a sequence of k = {len(via)} times, one per via point "
                                          f"(via has {len(via)}; k >= 1)")
        n_v, a_v = via_shapes([_model_time(t, u, f"t_v[{j}]") for j, t in enumerate(t_v)], n_v, a_v)
        check_via(q0, list(via), final, list(t_v), t_s, n, a, n_v, a_v, time_unit=u)
        if s_v0 is not None and (np.ndim(s_v0) != 1 or len(s_v0) != len(via)):
            raise DomainError("s_v0", s_v0, f"a sequence of k = {len(via)} values (or None)")
    elif via is None:
        check_point_to_point(q0, final, t_s, n, a, time_unit=u)
    else:
        if isinstance(n_v, str) or isinstance(a_v, str):
            n_v, a_v = term_shape(_model_time(t_v, u, "t_v"), n_v, a_v, ("a_v", "t_v", "n_v"))
        check_via(q0, via, final, t_v, t_s, n, a, n_v, a_v, time_unit=u)
    _check_solver(method, tol, max_iter, s_v0)
    nan = float("nan")
    if multi:
        inputs = dict(q0=[q0], via=[list(via)], final=[final], t_v=[list(t_v)], t_s=[t_s], n=[n],
                      a=[a], n_v=[n_v], a_v=[a_v])
    else:
        inputs = dict(
            q0=[q0], via=[nan if via is None else via], final=[final],
            t_v=[nan if t_v is None else t_v], t_s=[t_s], n=[n], a=[a],
            n_v=[nan if n_v is None else n_v], a_v=[nan if a_v is None else a_v],
        )
    if u != 1.0:
        inputs["time_unit"] = [u]
    b = solve_batch(inputs, method, tol, max_iter, None if s_v0 is None else [s_v0])
    if b.status[0] == "infeasible":
        if multi:
            j = int(np.flatnonzero(np.abs(1.0 - b.r[0]) <= SINGULAR_RATE)[0])
            raise InfeasibleError(
                f"r[{j}] = P(t_v[{j}]; the next term) = 1 and via[{j}] = {via[j]!r} is not reached "
                "by the later terms: no trajectory through the via points exists for these times "
                "and shapes")
        raise InfeasibleError(
            f"r = P(t_v; t_s, n, a) = 1 and via = {via!r} != final = {final!r}: no trajectory "
            "through the via point exists for these t_v, t_s, n, a"
        )
    def f(x):
        return float(x[0])
    if multi:
        def seq(x):
            return tuple(float(v) for v in x)
        return Solution(
            q0=float(q0), via=seq(via), final=float(final), t_v=seq(t_v), t_s=float(t_s),
            n=float(n), a=float(a), n_v=seq(n_v), a_v=seq(a_v), method=method,
            S_v=b.S_v[0].copy(), zeta=f(b.zeta), zeta_v=b.zeta_v[0].copy(), r=b.r[0].copy(),
            iterations=int(b.iterations[0]), status=str(b.status[0]), trace=b.traces[0],
            predicted_iterations=f(b.predicted), miss=f(b.miss), allowed=f(b.allowed), time_unit=u,
        )
    return Solution(
        q0=float(q0), via=None if via is None else float(via), final=float(final),
        t_v=None if t_v is None else float(t_v), t_s=float(t_s), n=float(n), a=float(a),
        n_v=None if n_v is None else float(n_v), a_v=None if a_v is None else float(a_v),
        method=method, S_v=f(b.S_v), zeta=f(b.zeta), zeta_v=f(b.zeta_v), r=f(b.r),
        iterations=int(b.iterations[0]), status=str(b.status[0]), trace=b.traces[0],
        predicted_iterations=f(b.predicted), miss=f(b.miss),
        allowed=f(b.allowed), time_unit=u,
    )


def _model_time(t, u, name):
    """A time given to a shape rule, in the model's unit (``t / u``); a non-number is a
    :class:`DomainError` naming ``name``."""
    if isinstance(t, bool) or not isinstance(t, int | float | np.integer | np.floating):
        raise DomainError(name, t, "a finite real number is required")
    return float(t) / u


def _check_solver(method, tol, max_iter, s_v0):
    if method not in METHODS:
        raise DomainError("method", method, "one of " + ", ".join(map(repr, METHODS)))
    if isinstance(tol, bool) or not (
        isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0
    ):
        raise DomainError("tol", tol, "a finite tol >= 0 (0: iterate until S_v stops changing)")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise DomainError("max_iter", max_iter, "an integer >= 0")
    if s_v0 is not None and not np.all(np.isfinite(np.asarray(s_v0, dtype=float))):
        raise DomainError("s_v0", s_v0, "a finite real number (or None: start at the via point)")


def _batch_inputs(inputs: dict) -> dict:
    """The inputs as float arrays, ``(N,)`` each (via inputs ``(N, k)`` for ``k`` via points)."""
    missing = [k for k in INPUTS if k not in inputs]
    if missing:
        raise KeyError(f"inputs lack {', '.join(missing)}")
    p = {k: np.atleast_1d(np.asarray(inputs[k], dtype=float)) for k in INPUTS}
    N = p["q0"].shape[0]
    via_shape = p["via"].shape if p["via"].ndim == 2 and p["via"].shape[1] >= 1 else (N,)
    if via_shape[0] != N or any(v.shape != (via_shape if k in VIA_INPUTS else (N,))
                                for k, v in p.items()):
        raise ValueError("every input must have the same shape (N,), the via inputs (N,) or (N, k)")
    if inputs.get("time_unit") is not None:  # one for all or one per case
        u = np.asarray(inputs["time_unit"], dtype=float)
        if u.shape not in ((), (1,), (N,)):
            raise ValueError(f"time_unit must be one number or one per case (N = {N},), "
                             f"got shape {u.shape}")
        p["time_unit"] = np.broadcast_to(u, (N,)).copy()
    return p


def solve_batch(inputs: dict, method="closed-form", tol=1e-12, max_iter=100_000, s_v0=None,
                divergence_steps: int = 25, checked: bool = False) -> BatchSolution:
    """Solve ``N`` cases at once.

    Parameters
    ----------
    inputs : dict of array_like
        ``q0, via, final, t_v, t_s, n, a, n_v, a_v``, each of shape ``(N,)``; ``via = NaN``
        marks a point-to-point case (its ``t_v, n_v, a_v`` are ignored).  ``via, t_v, n_v, a_v``
        of shape ``(N, k)`` are ``k`` via points per case (docs/model.md, "13. Several via
        points"; a row of NaN ``via`` is point to point); ``S_v, zeta_v, r`` are then ``(N, k)``.
        An optional ``time_unit`` (one number or ``(N,)``, seconds per model time unit, > 0)
        solves the model in ``t / time_unit`` (docs/model.md, "15. Time scale").
    method : {"closed-form", "fixed-point"}
    s_v0 : array_like or None
        Starting values of the iteration (``(N, k)`` for ``k`` via points); None or NaN entries
        start at the via point.
    checked : bool
        The caller has found every case in the domain (:func:`pipeline.core.domain.in_domain`, as
        the design search filters its candidates): the domain check is not repeated.

    Returns
    -------
    BatchSolution
        Cases with ``r == 1`` and ``via != final`` (a zero diagonal ``1 - r_j`` with a nonzero
        right-hand side) get status ``"infeasible"`` and NaN results.
    """
    given = _batch_inputs(inputs)
    N = given["q0"].shape[0]
    multi = given["via"].ndim == 2
    _check_solver(method, tol, max_iter, None)
    if not checked:
        check_batch(given)
    p = model_times(given)  # the model's times (given itself without a time_unit)
    w = via_columns(p)
    k = w["via"].shape[1]
    via_mask = ~np.isnan(w["via"][:, 0])

    # P(t_j; T_i) of every via time and later term (r_j = P(t_j; T_(j+1))), NaN point to point
    sub = model.step_matrix(w["t_v"][via_mask], p["t_s"][via_mask], p["n"][via_mask],
                            p["a"][via_mask], w["n_v"][via_mask], w["a_v"][via_mask])
    P = [{i: _scatter(x, via_mask) for i, x in row.items()} for row in sub]
    R = [{i: _scatter(x, via_mask) for i, x in row.items()} for row in model.rounding_matrix(
        w["t_v"][via_mask], p["t_s"][via_mask], p["n"][via_mask], p["a"][via_mask],
        w["n_v"][via_mask], w["a_v"][via_mask])]
    r = np.stack([P[j][j + 1] for j in range(k)], axis=1)
    # level: S_j = S_(j+1) exactly (k = 1: via == final gives S_v* = S_f, where the formula's
    # rounding would leave an end term of 1e-14)
    exact, singular, level = _back_substitute(w["via"], p["final"], r, P, via_mask)
    infeasible = (singular & ~level).any(axis=1)

    status = np.full(N, "exact", dtype=object)
    iterations = np.zeros(N, dtype=np.int64)
    traces: list = [None] * N
    predicted = np.full(N, np.nan)
    if method == "closed-form":
        S_v = exact
    else:
        start = w["via"] if s_v0 is None else np.asarray(s_v0, float).reshape(-1, k)
        start = np.broadcast_to(start, (N, k))
        start = np.where(np.isnan(start), w["via"], start)
        run = via_mask & ~infeasible
        S_v = np.where(run[:, None], start, np.nan)
        r_max = r.max(axis=1)
        if tol > 0:
            q = {key: v[run] for key, v in p.items()}
            thr = stop_threshold(tol, q["q0"], q["via"], q["final"], exact[run] if multi else exact[run, 0])
            e0 = np.abs(start[run] - exact[run]).max(axis=1)
            predicted[run] = predicted_iterations(r_max[run], e0, 0.0, thr)
        it, st, log = _iterate(p, w, r, P, S_v, run, tol, max_iter, divergence_steps)
        iterations[run] = it[run]
        status[run] = st[run]
        traces = _traces(p, w, r, P, log, N, multi)

    status[infeasible] = "infeasible"
    S_v = np.where((infeasible | ~via_mask)[:, None], np.nan, S_v)
    # the end term's zeta: from S_v, point to point from q0
    zeta_end = model.zeta(np.where(via_mask, S_v[:, -1], p["q0"]), p["final"], p["t_s"], p["n"],
                          p["a"])
    zeta_v = np.full((N, k), np.nan)
    for j in range(k):
        prev = p["q0"] if j == 0 else S_v[:, j - 1]
        zeta_v[via_mask, j] = model.zeta(prev[via_mask], S_v[via_mask, j], w["t_v"][via_mask, j],
                                         w["n_v"][via_mask, j], w["a_v"][via_mask, j])
        # a term that is empty in the exact solution has zeta = inf in both solvers (convention)
        zeta_v[via_mask & (exact[:, j] == (p["q0"] if j == 0 else exact[:, j - 1])), j] = np.inf
    zeta_end[level[:, -1]] = np.inf
    zeta_end[infeasible] = np.nan
    zeta_v[infeasible] = np.nan
    # the iteration passes the via point to what was asked (tol x the motion), not to its
    # rounding floor: near r = 1 that floor is as inaccurate as the closed form
    slack = (np.where(via_mask, tol * _motion(p["q0"], p["via"], p["final"]), 0.0)
             if method == "fixed-point" else np.zeros(N))
    miss, allowed = _misses(p, S_v, slack, P, R)
    miss[infeasible] = np.nan
    solved = (status == "exact") | (status == "converged")
    status[solved & ~(miss <= allowed)] = "inaccurate"
    if not multi:
        S_v, zeta_v, r = S_v[:, 0], zeta_v[:, 0], r[:, 0]
    return BatchSolution(
        inputs=given, S_v=S_v, zeta=zeta_end, zeta_v=zeta_v, r=r, iterations=iterations,
        status=status, traces=traces, predicted=predicted, miss=miss, allowed=allowed,
    )


def _scatter(x, mask):
    out = np.full(mask.shape, np.nan)
    out[mask] = x
    return out


def _iterate(p, w, r, P, S_v, run, tol, max_iter, divergence_steps):
    """Run the iteration (eq. 9; ``k`` via points: ``S_j <- S_j + (theta_j - S(t_j))`` for all
    ``j``, :func:`_step`) on the cases in ``run``, vectorized over the still-active ones."""
    N = S_v.shape[0]
    iterations = np.zeros(N, dtype=np.int64)
    status = np.full(N, "", dtype=object)
    idx = np.flatnonzero(run)
    # the still-active cases' inputs, taken once and narrowed as cases stop
    S = S_v[idx]  # a copy (fancy indexing); no step writes into an array it made
    theta, final, rr, r_max = w["via"][idx], p["final"][idx], r[idx], r.max(axis=1)[idx]
    Pi = [{i: x[idx] for i, x in row.items()} for row in P]
    moved, top = _threshold_parts(tol, p["q0"][idx], theta, final)
    prev = np.full(S.shape, np.nan)
    log_idx, log_S = [idx], [S]
    k = 0
    while idx.size:
        resid = _residuals(S, theta, final, rr, Pi)
        if tol > 0:
            done = (np.abs(resid) <= _threshold(moved, top, S)[:, None]).all(axis=1)
        else:  # tol = 0: stop once a step leaves S_v unchanged in float64
            done = (S == prev).all(axis=1)
        diverging = ~done & (r_max >= 1.0) & ((k >= divergence_steps) | (np.abs(S).max(axis=1) > 1e150))
        limit = ~done & ~diverging & (k >= max_iter)
        stop = done | diverging | limit
        if stop.any():
            j = idx[stop]
            iterations[j] = k
            status[j] = np.where(done[stop], "converged",
                                 np.where(diverging[stop], "diverged", "max-iter"))
            S_v[j] = S[stop]
            keep = ~stop
            idx, S, prev = idx[keep], S[keep], prev[keep]
            if not idx.size:
                break
            theta, final, rr, r_max = theta[keep], final[keep], rr[keep], r_max[keep]
            moved, top = moved[keep], top[keep]
            Pi = [{i: x[keep] for i, x in row.items()} for row in Pi]
        prev = S
        S = _step(S, theta, final, rr, Pi)
        k += 1
        log_idx.append(idx)
        log_S.append(S)
    return iterations, status, (log_idx, log_S)


def _traces(p, w, r, P, log, N, multi):
    """Per-case trace DataFrames from the per-step logs of :func:`_iterate` (columns per via
    point ``S_v[j]``, ``zeta_v[j]``, ``residual[j]`` for via inputs given per via point)."""
    log_idx, log_S = log
    if len(log_idx) == 0 or not any(len(x) for x in log_idx):
        return [None] * N
    idx = np.concatenate(log_idx)
    S = np.concatenate(log_S)
    step = np.repeat(np.arange(len(log_idx)), [len(x) for x in log_idx])
    order = np.argsort(idx, kind="stable")
    idx, S, step = idx[order], S[order], step[order]
    q = {key: v[idx] for key, v in p.items()}
    wq = {key: v[idx] for key, v in w.items()}
    with np.errstate(over="ignore", invalid="ignore"):
        resid = _residuals(S, wq["via"], q["final"], r[idx], [{i: x[idx] for i, x in row.items()}
                                                             for row in P])
        zeta_e = model.zeta(S[:, -1], q["final"], q["t_s"], q["n"], q["a"])
        zeta_v = np.stack([model.zeta(q["q0"] if j == 0 else S[:, j - 1], S[:, j], wq["t_v"][:, j],
                                      wq["n_v"][:, j], wq["a_v"][:, j]) for j in range(S.shape[1])],
                          axis=1)
    counts = np.bincount(idx, minlength=N)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    K = S.shape[1]
    traces: list = [None] * N
    for n in np.flatnonzero(counts):
        s = slice(bounds[n], bounds[n + 1])
        if multi:
            cols = {"i": step[s], **{f"S_v[{j}]": S[s, j] for j in range(K)}, "zeta": zeta_e[s],
                    **{f"zeta_v[{j}]": zeta_v[s, j] for j in range(K)},
                    **{f"residual[{j}]": resid[s, j] for j in range(K)}}
        else:
            cols = {"i": step[s], "S_v": S[s, 0], "zeta": zeta_e[s], "zeta_v": zeta_v[s, 0],
                    "residual": resid[s, 0]}
        traces[n] = pd.DataFrame(cols)
    return traces
