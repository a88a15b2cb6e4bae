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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from . import model
from .domain import (
    INPUTS,
    DomainError,
    InfeasibleError,
    check_batch,
    check_point_to_point,
    check_via,
)
from .metrics import step_metrics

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
    "PASS_TOL",
]

METHODS = ("closed-form", "fixed-point")
STATUSES = ("exact", "converged", "inaccurate", "diverged", "max-iter", "infeasible")
#: A solution passes its waypoints to ``PASS_TOL * max(|q0|, |via|, |final|)`` (measured:
#: <= 7e-13 inside the numerical domain away from r = 1; ``docs/model.md``, "Numerical domain").
PASS_TOL = 1e-10
TRACE_COLUMNS = ("i", "S_v", "zeta", "zeta_v", "residual")
_EPS = np.finfo(float).eps
_SINGULAR = 8 * _EPS  # |1 - r| at or below this counts as r = 1
_ROUNDING = 4 * _EPS  # error of a rounded r (measured <= 2.2 eps), relative to |S_v - S_f|
#: The stopping rule's floor, relative to the positions the residual combines: its rounding is a
#: few ulps of |S_v|, and a bound of only a few ulps stalls the iteration (Fig. 4: 7 extra steps)
_RESIDUAL_FLOOR = 64 * _EPS


def stop_threshold(tol, q0, via, final, S_v):
    """The stopping rule's bound on ``|S(t_v) - via|``: ``max(tol D, 64 eps max(|via|, |S_f|, |S_v|))``.

    ``D`` is the shorter nonzero move of ``|via - q0|``, ``|final - via|`` (0 if both are 0).
    """
    via, final, S_v = (np.asarray(x, float) for x in (via, final, S_v))
    floor = _RESIDUAL_FLOOR * np.maximum(np.maximum(np.abs(via), np.abs(final)), np.abs(S_v))
    out = np.maximum(tol * _motion(q0, via, final), floor)
    return out[()] if out.ndim == 0 else out


def _motion(q0, via, final):
    """The shorter nonzero move of ``|via - q0|``, ``|final - via|`` (0 if both are 0)."""
    q0, via, final = (np.asarray(x, float) for x in (q0, via, final))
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

    ``miss`` is ``|S(t) - waypoint|`` at the waypoint (``q0``, the via point, ``S_f``) furthest
    beyond its tolerance ``allowed`` (NaN where there is no trajectory, inf where it is not
    finite; at the via point plus ``4 eps |S_v - S_f|``, what the rounding of ``r`` leaves);
    ``status`` is ``"inaccurate"`` where ``miss > allowed``.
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
    def is_via(self) -> np.ndarray:
        return ~np.isnan(self.inputs["via"])

    def subset(self, mask) -> BatchSolution:
        """The cases selected by a boolean mask or an index array (profiles only need these)."""
        return replace(self, inputs={k: v[mask] for k, v in self.inputs.items()},
                       S_v=self.S_v[mask], zeta=self.zeta[mask], zeta_v=self.zeta_v[mask],
                       r=self.r[mask], iterations=self.iterations[mask],
                       status=self.status[mask], predicted=self.predicted[mask],
                       miss=self.miss[mask], allowed=self.allowed[mask],
                       traces=[t for t, keep in zip(self.traces, _as_mask(mask, len(self.traces)),
                                                    strict=True) if keep])

    def profiles(self, t, side: str = "left", order: int = 3):
        """Profiles of all cases on times ``t`` of shape ``(N, M)``: ``(order + 1, N, M)``.

        The signature fits :func:`pipeline.metrics.trajectory_metrics`.
        """
        return _profiles(self.inputs, self.S_v, t, order, side)

    def terms(self):
        """The trajectories as sums of held unit steps (:func:`pipeline.model.via_point_terms`)."""
        p = self.inputs
        return model.via_point_terms(p["q0"], self.S_v, p["final"], p["t_v"], p["t_s"], p["n"],
                                     p["a"], p["n_v"], p["a_v"])

    def metrics(self, samples: int = 501, refine: int = 40) -> dict:
        """Every :data:`pipeline.metrics.METRICS` of every case, by the compiled kernel
        (:func:`pipeline.metrics.step_metrics`; docs/model.md, "10. Metrics")."""
        p = self.inputs
        return step_metrics(self.terms(), p["t_v"], p["t_s"], p["q0"], p["via"], p["final"],
                            samples=samples, refine=refine)

    def messages(self) -> np.ndarray:
        """One line per case saying why it has no good solution ("" for the others)."""
        out = np.full(self.status.shape, "", dtype=object)
        out[self.status == "infeasible"] = "r = 1 and via != final: no trajectory through the via point"
        for k in np.flatnonzero(self.status == "inaccurate"):
            out[k] = (f"inaccurate: the trajectory misses a waypoint by {self.miss[k]:.3g} "
                      f"(allowed {self.allowed[k]:.3g}; r = {self.r[k]:.6g})")
        return out


def pass_tolerance(p: dict, k=slice(None)):
    """How close a solution must pass its waypoints: ``PASS_TOL * max(|q0|, |via|, |final|)``."""
    with np.errstate(invalid="ignore"):
        W = np.fmax(np.fmax(np.abs(p["q0"][k]), np.abs(p["final"][k])), np.abs(p["via"][k]))
    return PASS_TOL * W


def _misses(p: dict, S_v, via_slack) -> tuple[np.ndarray, np.ndarray]:
    """``|S(t) - waypoint|`` at ``0, t_v, t_s`` (point to point: ``0, t_s``) and its tolerance,
    at the waypoint furthest beyond it: ``(miss, allowed)``, miss inf where not finite.

    ``via_slack`` widens the via point's tolerance (the stopping rule's bound)."""
    via = ~np.isnan(p["via"])
    N = p["t_s"].shape[0]
    t = np.stack([np.zeros(N), np.where(via, p["t_v"], p["t_s"]), p["t_s"]], axis=1)
    want = np.stack([p["q0"], np.where(via, p["via"], p["final"]), p["final"]], axis=1)
    tol = pass_tolerance(p)[:, None] + np.stack([np.zeros(N), via_slack, np.zeros(N)], axis=1)
    with np.errstate(all="ignore"):  # a non-finite trajectory is a miss, reported as inf
        q = _profiles(p, np.where(via, S_v, p["q0"]), t, 0, "left")[0]
        miss = np.abs(q - want)
        # r is rounded (<= 2.2 eps against 50-digit arithmetic, measured) and the evaluation shares
        # it, so it cannot see the via miss (r_true - r)(S_v - S_f) that this leaves: add a bound
        miss[:, 1] += np.where(via, _ROUNDING * np.abs(S_v - p["final"]), 0.0)
        miss = np.where(np.isfinite(miss), miss, np.inf)
        worst = np.argmax(np.where(tol > 0, miss / tol, np.where(miss > 0, np.inf, 0.0)), axis=1)
    k = np.arange(N)
    return miss[k, worst], tol[k, worst]


def _as_mask(mask, n):
    m = np.zeros(n, bool)
    m[mask] = True
    return m


def _profiles(p: dict, S_v, t, order, side):
    col = {k: np.asarray(v, float)[:, None] for k, v in p.items()}
    S_v = np.asarray(S_v, float)[:, None]
    via = ~np.isnan(col["via"])
    ptp = None
    if not via.all():
        ptp = model.point_to_point(t, col["q0"], col["final"], col["t_s"], col["n"], col["a"], order)
        if not via.any():
            return ptp
    # point-to-point rows get harmless via-term parameters (masked out below)
    vp = model.via_point(
        t, col["q0"], np.where(via, S_v, col["q0"]), col["final"],
        np.where(via, col["t_v"], 0.5 * col["t_s"]), col["t_s"], col["n"], col["a"],
        np.where(via, col["n_v"], 2.0), np.where(via, col["a_v"], 0.0), order, side,
    )
    return vp if ptp is None else np.where(via, vp, ptp)


@dataclass(frozen=True)
class Solution:
    """One solved trajectory (from :func:`solve`).

    Attributes
    ----------
    S_v, zeta, zeta_v, r : float
        Feedback value, eq. (10)'s zeta and zeta_v, and the contraction rate (NaN for
        point-to-point except ``zeta``).
    iterations : int
        Steps of iteration (9) taken (0 for the closed form).
    status : str
        ``"exact"`` (closed form), ``"converged"``, ``"inaccurate"`` (solved, but the trajectory
        misses a waypoint by more than :func:`pass_tolerance`: ``miss``), ``"diverged"`` or
        ``"max-iter"``.
    trace : pandas.DataFrame or None
        Fixed-point only: columns ``i, S_v, zeta, zeta_v, residual`` (``residual = S(t_v) - via``).
    predicted_iterations : float
        :func:`predicted_iterations` for this case (NaN for the closed form).
    miss, allowed : float
        ``|S(t) - waypoint|`` at the waypoint furthest beyond its tolerance, and that tolerance
        (:class:`BatchSolution`).
    """

    q0: float
    via: float | None
    final: float
    t_v: float | None
    t_s: float
    n: float
    a: float
    n_v: float | None
    a_v: float | None
    method: str
    S_v: float
    zeta: float
    zeta_v: float
    r: float
    iterations: int
    status: str
    trace: pd.DataFrame | None = field(repr=False)
    predicted_iterations: float
    miss: float = math.nan
    allowed: float = math.nan

    def evaluate(self, t, derivative: int = 0, side: str = "left"):
        """Position (``derivative=0``) or its ``derivative``-th time derivative at times ``t``."""
        return self.profile(t, derivative, side)[derivative]

    def profile(self, t, order: int = 3, side: str = "left"):
        """All derivatives up to ``order`` at times ``t``: shape ``(order + 1,) + t.shape``."""
        t = np.asarray(t, dtype=float)
        if self.via is None:
            return model.point_to_point(t, self.q0, self.final, self.t_s, self.n, self.a, order)
        return model.via_point(
            t, self.q0, self.S_v, self.final, self.t_v, self.t_s, self.n, self.a, self.n_v,
            self.a_v, order, side,
        )


def solve(
    q0, via, final, t_v, t_s, n, a, n_v=None, a_v=None, method="closed-form", tol=1e-12,
    max_iter=100_000, s_v0=None,
) -> Solution:
    """Solve one IOSTV-HF trajectory; ``via=None`` (and ``t_v=None``) for point to point.

    Raises :class:`DomainError` outside the validity domain and :class:`InfeasibleError` when
    ``r == 1`` and ``via != final``; a solution that misses its waypoints is returned with
    status ``"inaccurate"``.
    """
    if via is None:
        check_point_to_point(q0, final, t_s, n, a)
    else:
        check_via(q0, via, final, t_v, t_s, n, a, n_v, a_v)
    _check_solver(method, tol, max_iter, s_v0)
    nan = float("nan")
    inputs = dict(
        q0=[q0], via=[nan if via is None else via], final=[final],
        t_v=[nan if t_v is None else t_v], t_s=[t_s], n=[n], a=[a],
        n_v=[nan if n_v is None else n_v], a_v=[nan if a_v is None else a_v],
    )
    b = solve_batch(inputs, method, tol, max_iter, None if s_v0 is None else [s_v0])
    if b.status[0] == "infeasible":
        raise InfeasibleError(
            f"r = P(t_v; t_s, n, a) = 1 and via = {via!r} != final = {final!r}: no trajectory "
            "through the via point exists for these t_v, t_s, n, a"
        )
    def f(x):
        return float(x[0])
    return Solution(
        q0=float(q0), via=None if via is None else float(via), final=float(final),
        t_v=None if t_v is None else float(t_v), t_s=float(t_s), n=float(n), a=float(a),
        n_v=None if n_v is None else float(n_v), a_v=None if a_v is None else float(a_v),
        method=method, S_v=f(b.S_v), zeta=f(b.zeta), zeta_v=f(b.zeta_v), r=f(b.r),
        iterations=int(b.iterations[0]), status=str(b.status[0]), trace=b.traces[0],
        predicted_iterations=f(b.predicted), miss=f(b.miss),
        allowed=f(b.allowed),
    )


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


def solve_batch(inputs: dict, method="closed-form", tol=1e-12, max_iter=100_000, s_v0=None,
                divergence_steps: int = 25) -> BatchSolution:
    """Solve ``N`` cases at once.

    Parameters
    ----------
    inputs : dict of array_like
        ``q0, via, final, t_v, t_s, n, a, n_v, a_v``, each of shape ``(N,)``; ``via = NaN``
        marks a point-to-point case (its ``t_v, n_v, a_v`` are ignored).
    method : {"closed-form", "fixed-point"}
    s_v0 : array_like or None
        Starting values of the iteration; None or NaN entries start at the via point.

    Returns
    -------
    BatchSolution
        Cases with ``r == 1`` and ``via != final`` get status ``"infeasible"`` and NaN results.
    """
    missing = [k for k in INPUTS if k not in inputs]
    if missing:
        raise KeyError(f"inputs lack {', '.join(missing)}")
    p = {k: np.atleast_1d(np.asarray(inputs[k], dtype=float)) for k in INPUTS}
    N = p["q0"].shape[0]
    if any(v.shape != (N,) for v in p.values()):
        raise ValueError("every input must have the same shape (N,)")
    _check_solver(method, tol, max_iter, None)
    check_batch(p)
    via_mask = ~np.isnan(p["via"])

    r = np.full(N, np.nan)
    r[via_mask] = model.contraction_rate(
        p["t_v"][via_mask], p["t_s"][via_mask], p["n"][via_mask], p["a"][via_mask]
    )
    # r within a few ulps of 1 makes 1 - r pure rounding noise: treated as r = 1
    singular = via_mask & (np.abs(1.0 - r) <= _SINGULAR)
    on_final = via_mask & (p["via"] == p["final"])
    # via == final: S_v* = S_f exactly (the formula's rounding would leave an end term of 1e-14)
    exact = np.where(on_final, p["final"], np.where(
        singular, np.nan, model.fixed_point(p["via"], p["final"], np.where(singular, 0.0, r))))
    infeasible = singular & ~on_final

    status = np.full(N, "exact", dtype=object)
    iterations = np.zeros(N, dtype=np.int64)
    traces: list = [None] * N
    predicted = np.full(N, np.nan)
    if method == "closed-form":
        S_v = exact
    else:
        start = np.asarray(p["via"] if s_v0 is None else np.broadcast_to(s_v0, (N,)), float)
        start = np.where(np.isnan(start), p["via"], start)
        run = via_mask & ~infeasible
        S_v = np.where(run, start, np.nan)
        if tol > 0:
            q = {k: v[run] for k, v in p.items()}
            predicted[run] = predicted_iterations(
                r[run], start[run], exact[run],
                stop_threshold(tol, q["q0"], q["via"], q["final"], exact[run]))
        it, st, log = _iterate(p, r, S_v, run, tol, max_iter, divergence_steps)
        iterations[run] = it[run]
        status[run] = st[run]
        traces = _traces(p, r, log, N)

    status[infeasible] = "infeasible"
    S_v = np.where(infeasible | ~via_mask, np.nan, S_v)
    zeta_end = np.where(
        via_mask,
        model.zeta(np.where(via_mask, S_v, p["q0"]), p["final"], p["t_s"], p["n"], p["a"]),
        model.zeta(p["q0"], p["final"], p["t_s"], p["n"], p["a"]),
    )
    zeta_v = np.full(N, np.nan)
    zeta_v[via_mask] = model.zeta(
        p["q0"][via_mask], S_v[via_mask], p["t_v"][via_mask], p["n_v"][via_mask],
        p["a_v"][via_mask],
    )
    # a term that is empty in the exact solution has zeta = inf in both solvers (convention)
    zeta_end[on_final] = np.inf
    zeta_v[via_mask & (exact == p["q0"])] = np.inf
    zeta_end[infeasible] = np.nan
    zeta_v[infeasible] = np.nan
    # the iteration passes the via point to what was asked (tol x the motion), not to its
    # rounding floor: near r = 1 that floor is as inaccurate as the closed form
    slack = np.where(via_mask, tol * _motion(p["q0"], p["via"], p["final"]), 0.0)
    slack = slack if method == "fixed-point" else np.zeros(N)
    miss, allowed = _misses(p, S_v, slack)
    miss[infeasible] = np.nan
    solved = (status == "exact") | (status == "converged")
    status[solved & ~(miss <= allowed)] = "inaccurate"
    return BatchSolution(
        inputs=p, S_v=S_v, zeta=zeta_end, zeta_v=zeta_v, r=r, iterations=iterations,
        status=status, traces=traces, predicted=predicted, miss=miss, allowed=allowed,
    )


def _iterate(p, r, S_v, run, tol, max_iter, divergence_steps):
    """Run iteration (9) on the cases in ``run``, vectorized over the still-active ones."""
    N = S_v.shape[0]
    iterations = np.zeros(N, dtype=np.int64)
    status = np.full(N, "", dtype=object)
    idx = np.flatnonzero(run)
    S = S_v[idx].copy()
    prev = np.full(idx.size, np.nan)
    log_idx, log_S = [idx], [S.copy()]
    k = 0
    while idx.size:
        resid = S + r[idx] * (p["final"][idx] - S) - p["via"][idx]
        if tol > 0:
            done = np.abs(resid) <= stop_threshold(tol, p["q0"][idx], p["via"][idx],
                                                   p["final"][idx], S)
        else:  # tol = 0: stop once a step leaves S_v unchanged in float64
            done = S == prev
        diverging = ~done & (r[idx] >= 1.0) & ((k >= divergence_steps) | (np.abs(S) > 1e150))
        limit = ~done & ~diverging & (k >= max_iter)
        stop = done | diverging | limit
        if stop.any():
            j = idx[stop]
            iterations[j] = k
            status[j] = np.where(done[stop], "converged",
                                 np.where(diverging[stop], "diverged", "max-iter"))
            S_v[j] = S[stop]
            idx, S = idx[~stop], S[~stop]
            prev = prev[~stop]
            if not idx.size:
                break
        prev = S
        S = p["via"][idx] - r[idx] * (p["final"][idx] - S)  # eq. (9)
        k += 1
        log_idx.append(idx)
        log_S.append(S.copy())
    return iterations, status, (log_idx, log_S)


def _traces(p, r, log, N):
    """Per-case trace DataFrames from the per-step logs of :func:`_iterate`."""
    log_idx, log_S = log
    if len(log_idx) == 0 or not any(len(x) for x in log_idx):
        return [None] * N
    idx = np.concatenate(log_idx)
    S = np.concatenate(log_S)
    step = np.concatenate([np.full(len(x), i) for i, x in enumerate(log_idx)])
    order = np.argsort(idx, kind="stable")
    idx, S, step = idx[order], S[order], step[order]
    q = {k: v[idx] for k, v in p.items()}
    with np.errstate(over="ignore", invalid="ignore"):
        resid = S + r[idx] * (q["final"] - S) - q["via"]
        zeta_e = model.zeta(S, q["final"], q["t_s"], q["n"], q["a"])
        zeta_v = model.zeta(q["q0"], S, q["t_v"], q["n_v"], q["a_v"])
    counts = np.bincount(idx, minlength=N)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    traces: list = [None] * N
    for k in np.flatnonzero(counts):
        s = slice(bounds[k], bounds[k + 1])
        traces[k] = pd.DataFrame(
            {"i": step[s], "S_v": S[s], "zeta": zeta_e[s], "zeta_v": zeta_v[s],
             "residual": resid[s]}
        )
    return traces
