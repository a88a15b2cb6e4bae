"""Automatic shape design: ``(n, a, n_v, a_v)`` found for stated goals, and Pareto fronts.

The article leaves the shape parameters to the user ("there is not an existing method to obtain
the best parameters").  Here a user states :class:`Goals` and the search does the rest:

- goals that fix parameters exactly use the closed forms of MODEL.md (:mod:`pipeline.shapes`):
  C1 at ``t_v`` sets ``a_v = t_v - log_{n_v} t_v``, C2 sets ``(n_v, a_v)``, rest at ``t_s`` sets
  ``a`` (``rest = "v"``) or ``(n, a)`` (``rest = "va"``);
- the remaining parameters are searched in coordinates where every candidate is pole-free:
  a free base is ``m = exp(exp(x))`` and a free shape ``b = pole_bound(T) - exp(y)``; under a
  zero-slope rule the base is confined to ``(1, m_max(T))``, the interval where the rule's shape
  stays below the pole bound (:func:`pipeline.shapes.max_slope_log_base`);
- with ``minimize = "t_s"`` the durations are searched too (``t_v / t_s`` fixed);
- one objective: :func:`scipy.optimize.differential_evolution` (vectorized over the population,
  feasibility rules for the hard constraints) then a vectorized compass-search polish (no
  finite differences); two or three objectives: NSGA-II (pymoo), the front filtered with
  :func:`non_dominated`.

Hard constraints are no overshoot and the joint limits; a goal set that cannot be met is returned
with ``status = "infeasible"``, what is violated and by how much, and the closest trade-off found
(the least violation), never as a silent best effort.  Continuity rules that cannot hold at the
given times (C1 or C2 need ``t_v > 1``, rest needs ``t_s > 1``: the method is not time-unit
invariant) are relaxed to the nearest attainable level and reported the same way.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np
import pandas as pd

from . import shapes
from .domain import pole_bound
from .metrics import trajectory_metrics
from .paths import case_path
from .solvers import solve_batch

__all__ = [
    "CONTINUITY",
    "REST",
    "OBJECTIVES",
    "Goals",
    "Design",
    "design",
    "pareto_front",
    "non_dominated",
    "evaluate",
    "evaluate_one",
]

CONTINUITY = ("C0", "C1", "C2")
REST = ("none", "v", "va")
#: What can be minimised (or traded off in a front): name -> description.
OBJECTIVES = {
    "j_peak": "peak |jerk|",
    "a_peak": "peak |acceleration|",
    "v_peak": "peak |velocity|",
    "da_tv": "|acceleration jump at t_v|",
    "dj_tv": "|jerk jump at t_v|",
    "overshoot": "overshoot beyond the waypoints",
    "ratio": "t_s / T* (T*: exact time-optimal duration along the same path)",
    "t_s": "t_s under the limits (t_v / t_s fixed)",
}
PROBLEM_KEYS = ("q0", "via", "final", "t_v", "t_s")
SHAPE_KEYS = ("n", "a", "n_v", "a_v")
#: ln ln m of a free base: m from 1.001 to 1e4.
LNLN_BASE = (math.log(math.log(1.001)), math.log(math.log(1e4)))
#: ln(pole_bound - b) of a free shape: from 1e-4 to 1e3 below the pole bound.
LN_GAP = (math.log(1e-4), math.log(1e3))
#: ln of the time scale searched with minimize = "t_s".
LN_SCALE = (math.log(1 / 20), math.log(20))
#: Overshoot at most this times the waypoint span counts as none.
OVERSHOOT_TOL = 1e-9
#: Relative slack on the limits (rounding of the refined peaks).
LIMIT_SLACK = 1e-9
#: The search holds the limits with this relative margin: at an optimum on a limit its coarse
#: peaks (SEARCH_SAMPLES, SEARCH_REFINE) can lie ~1e-7 below the full-sampling peaks of the final
#: check, which then reported a design that touches its limit as infeasible.
SEARCH_MARGIN = 1e-6
#: Samples per side of t_v and golden-section steps per extremum while searching (the final
#: designs are re-evaluated with the defaults of :func:`pipeline.metrics.trajectory_metrics`).
SEARCH_SAMPLES = 101
SEARCH_REFINE = 12
FINAL_SAMPLES = 501
FINAL_REFINE = 40


@dataclass(frozen=True)
class Goals:
    """What a design must satisfy and what it minimises.

    Attributes
    ----------
    continuity : {"C0", "C1", "C2"}
        Continuity at ``t_v`` (C1, C2 by the closed-form rules).
    rest : {"none", "v", "va"}
        At ``t_s``: nothing, zero velocity, zero velocity and acceleration (closed form).
    no_overshoot : bool
        Stay inside the interval spanned by each pair of consecutive waypoints (hard).
    v_max, a_max, j_max : float
        Joint limits (hard); ``inf`` for none.
    q_min, q_max : float
        Joint position range (hard); infinite for none.
    minimize : str
        One of :data:`OBJECTIVES`.
    pareto : tuple of str
        Two or three :data:`OBJECTIVES` for a front instead of one optimum (empty: none).
    """

    continuity: str = "C0"
    rest: str = "none"
    no_overshoot: bool = False
    v_max: float = math.inf
    a_max: float = math.inf
    j_max: float = math.inf
    q_min: float = -math.inf
    q_max: float = math.inf
    minimize: str = "j_peak"
    pareto: tuple = ()

    def __post_init__(self):
        problems = goal_problems(**{f.name: getattr(self, f.name) for f in fields(self)})
        if problems:
            raise ValueError("{}: {}".format(*problems[0]))

    @property
    def limited(self) -> bool:
        return any(math.isfinite(x) for x in (self.v_max, self.a_max, self.j_max))

    @property
    def objectives(self) -> tuple:
        return tuple(self.pareto) if self.pareto else (self.minimize,)

    @property
    def free_times(self) -> bool:
        return "t_s" in self.objectives


def goal_problems(continuity="C0", rest="none", no_overshoot=False, v_max=math.inf,
                  a_max=math.inf, j_max=math.inf, q_min=-math.inf, q_max=math.inf,
                  minimize="j_peak", pareto=()) -> list[tuple[str, str]]:
    """``(goal, message)`` per unknown or inconsistent goal (the fields of :class:`Goals`)."""
    pareto = tuple(pareto)
    objectives = pareto or (minimize,)
    where = "pareto" if pareto else "minimize"
    limited = any(isinstance(x, int | float) and math.isfinite(x) for x in (v_max, a_max, j_max))
    out = []
    if continuity not in CONTINUITY:
        out.append(("continuity", f"{continuity!r}: allowed {', '.join(CONTINUITY)}"))
    if rest not in REST:
        out.append(("rest", f"{rest!r}: allowed {', '.join(REST)}"))
    for k, v in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max)):
        if not (isinstance(v, int | float) and not isinstance(v, bool) and v > 0):
            out.append((k, f"{v!r}: a number > 0 is required"))
    for k in objectives:
        if k not in OBJECTIVES:
            out.append((where, f"objective {k!r}: allowed {', '.join(OBJECTIVES)}"))
    if pareto and not 2 <= len(pareto) <= 3:
        out.append(("pareto", f"{list(pareto)}: give two or three objectives"))
    if len(set(pareto)) != len(pareto):
        out.append(("pareto", f"{list(pareto)}: an objective is repeated"))
    if not q_min < q_max:
        out.append(("q_min", f"{q_min!r} with q_max = {q_max!r}: needs q_min < q_max"))
    if "t_s" in objectives and not limited:
        out.append((where, 'minimising "t_s" needs a limit (v_max, a_max or j_max): without '
                           "one t_s can shrink without bound"))
    if no_overshoot and "overshoot" in objectives:
        out.append(("no_overshoot", "a hard goal: do not also minimise overshoot"))
    return out


# ---------------------------------------------------------------- the search space


def _level(name: str) -> int:
    return {"C0": 0, "C1": 1, "C2": 2, "none": 0, "v": 1, "va": 2}[name]


def _space(goals: Goals, via_level: int, end_level: int):
    """Names and ``(lo, hi)`` bounds of the free coordinates."""
    names, bounds = [], []
    for level, m, b in ((via_level, "n_v", "a_v"), (end_level, "n", "a")):
        if level == 0:
            names += [m, b]
            bounds += [LNLN_BASE, LN_GAP]
        elif level == 1:
            names.append(m)
            bounds.append((0.0, 1.0))
    if goals.free_times:
        names.append("scale")
        bounds.append(LN_SCALE)
    return names, bounds


def _term(level, xm, xb, T):
    """Base and shape of one term from its coordinates (NaN where the rule cannot hold)."""
    T = np.asarray(T, float)
    if level == 0:
        return np.exp(np.exp(xm)), pole_bound(T) - np.exp(xb)
    if level == 1:
        with np.errstate(invalid="ignore", divide="ignore"):
            hi = np.log(np.minimum(shapes.max_slope_log_base(T), 700.0)) - 1e-6
        lo = np.minimum(LNLN_BASE[0], hi - 1.0)
        m = np.exp(np.exp(lo + xm * (hi - lo)))
        return m, shapes.slope_shape(T, m)
    return shapes.curvature_shape(T)


def _decode(X, problem, names, via_level, end_level):
    """Model inputs (arrays of shape (K,)) of the candidates ``X`` (K, d)."""
    K = X.shape[0]
    col = dict(zip(names, X.T, strict=True))
    scale = np.exp(col["scale"]) if "scale" in col else np.ones(K)
    p = {k: np.full(K, float(problem[k])) for k in PROBLEM_KEYS}
    p["t_v"], p["t_s"] = p["t_v"] * scale, p["t_s"] * scale
    p["n_v"], p["a_v"] = _term(via_level, col.get("n_v"), col.get("a_v"), p["t_v"])
    p["n"], p["a"] = _term(end_level, col.get("n"), col.get("a"), p["t_s"])
    return {k: np.broadcast_to(np.asarray(v, float), (K,)).copy() for k, v in p.items()}


# ---------------------------------------------------------------- evaluation


#: Metrics :func:`evaluate` returns besides the objectives (``S_v`` last).
_METRICS = ("overshoot", "v_peak", "a_peak", "j_peak", "dv_tv", "da_tv", "dj_tv", "v_end",
            "a_end", "jerk_max", "jerk_min", "q_min", "q_max", "S_v")


def _span(p) -> np.ndarray:
    return np.maximum(np.abs(p["via"] - p["q0"]), np.abs(p["final"] - p["via"]))


def evaluate(params: dict, goals: Goals, samples: int = SEARCH_SAMPLES,
             refine: int = SEARCH_REFINE, margin: float = 0.0):
    """Objectives and constraint values of candidate designs.

    Parameters
    ----------
    params : dict of str to ndarray, shape (K,)
        Model inputs (``q0, via, final, t_v, t_s, n, a, n_v, a_v``).
    goals : Goals
    samples, refine : int
        Samples per side and refinement steps of the extrema
        (:func:`pipeline.metrics.trajectory_metrics`).
    margin : float
        Relative margin below the limits (the search uses :data:`SEARCH_MARGIN`).

    Returns
    -------
    values : dict of str to ndarray (K,)
        Every :data:`OBJECTIVES` entry (NaN where the candidate has no trajectory), the metrics
        and ``S_v``.
    G : ndarray, shape (K, c)
        Constraint values, feasible where ``<= 0`` (overshoot and limits, relative); columns
        named by :func:`constraint_names`.
    """
    with np.errstate(all="ignore"):  # extreme candidates overflow to inf/NaN: infeasible
        return _evaluate(params, goals, samples, refine, margin)


def _evaluate(params, goals, samples, refine, margin=0.0):
    p = {k: np.asarray(v, float) for k, v in params.items()}
    K = p["q0"].shape[0]
    values = {k: np.full(K, np.nan) for k in OBJECTIVES}
    ok = np.ones(K, bool)
    for k in SHAPE_KEYS + ("t_v", "t_s"):
        ok &= np.isfinite(p[k])
    with np.errstate(invalid="ignore"):
        ok &= (p["n"] > 1) & (p["n_v"] > 1) & (p["a"] < pole_bound(p["t_s"]))
        ok &= p["a_v"] < pole_bound(p["t_v"])
    metrics = {k: np.full(K, np.nan) for k in _METRICS}
    if ok.any():
        b = solve_batch({k: v[ok] for k, v in p.items()})
        good = np.flatnonzero(ok)[b.status == "exact"]
        ok[:] = False
        ok[good] = True
        if good.size:
            bb = b.subset(b.status == "exact")
            q = bb.inputs
            m = trajectory_metrics(bb.profiles, q["t_v"], q["t_s"], q["q0"], q["via"], q["final"],
                                   samples=samples, refine=refine)
            for k in _METRICS[:-1]:
                metrics[k][good] = m[k]
            metrics["S_v"][good] = bb.S_v
            if "ratio" in goals.objectives:
                values["ratio"][good] = _ratio(bb, m, goals)
    for k in ("j_peak", "a_peak", "v_peak", "overshoot"):
        values[k] = metrics[k]
    for k in ("da_tv", "dj_tv"):
        values[k] = np.abs(metrics[k])
    values["t_s"] = np.where(ok, p["t_s"], np.nan)
    values.update({k: v for k, v in metrics.items() if k not in values})
    return values, _constraints(values, p, goals, ok, margin)


def constraint_names(goals: Goals) -> list[str]:
    """Names of the columns of the constraint array of :func:`evaluate`."""
    names = ["trajectory"]
    if goals.no_overshoot:
        names.append("overshoot")
    names += [k for k in ("v_max", "a_max", "j_max") if math.isfinite(getattr(goals, k))]
    names += [k for k in ("q_min", "q_max") if math.isfinite(getattr(goals, k))]
    return names


def _constraints(values, p, goals, ok, margin=0.0):
    cols = [np.where(ok, -1.0, 1.0)]  # a candidate without a trajectory is infeasible
    if goals.no_overshoot:
        cols.append(values["overshoot"] / np.maximum(_span(p), 1e-300) - OVERSHOOT_TOL)
    for k, peak in (("v_max", "v_peak"), ("a_max", "a_peak"), ("j_max", "j_peak")):
        limit = getattr(goals, k)
        if math.isfinite(limit):
            cols.append(values[peak] / (limit * (1 + LIMIT_SLACK - margin)) - 1.0)
    span = np.maximum(_span(p), 1e-300)
    if math.isfinite(goals.q_min):
        cols.append((goals.q_min - values["q_min"]) / span)
    if math.isfinite(goals.q_max):
        cols.append((values["q_max"] - goals.q_max) / span)
    G = np.stack(cols, axis=1)
    return np.where(np.isnan(G), 1e3, G)


def _ratio(bb, m, goals):
    """``t_s / T*``, T* the exact 1-DOF optimum along the candidate's path, under the goal's
    limits where given and the candidate's own peaks otherwise (as the results tables do)."""
    from .baselines.optimum import path_optimal_duration

    q = bb.inputs
    out = np.full(q["t_s"].shape, np.nan)
    for i in range(out.size):
        v = goals.v_max if math.isfinite(goals.v_max) else m["v_peak"][i]
        a = goals.a_max if math.isfinite(goals.a_max) else m["a_peak"][i]
        s, pos, dq = case_path(bb, i)
        try:
            out[i] = q["t_s"][i] / path_optimal_duration(pos, v, a, dq_ds=dq, s=s)
        except ValueError:
            pass
    return out


def _violation(G) -> np.ndarray:
    return np.maximum(G, 0.0).sum(axis=1)


# ---------------------------------------------------------------- results


@dataclass
class Design:
    """Designs for one problem.

    Attributes
    ----------
    status : {"optimal", "infeasible"}
        ``"infeasible"``: some goal cannot be met; ``best`` is the closest trade-off found.
    message : str
        What is violated, by how much (empty when optimal).
    best : dict
        Model inputs of the best design (for a front: the front's point that minimises the
        first objective).
    values : dict
        Objectives and metrics of ``best`` (re-evaluated with full sampling).
    front : pandas.DataFrame or None
        Non-dominated designs (model inputs, objectives, violation), sorted by the first
        objective; None for a single objective.
    evaluations, seconds : int, float
    goals : Goals
        The goals searched (after relaxing an unattainable continuity or rest rule).
    """

    status: str
    message: str
    best: dict
    values: dict
    front: pd.DataFrame | None = None
    evaluations: int = 0
    seconds: float = 0.0
    goals: Goals = field(default_factory=Goals)


def _attainable(goals: Goals, problem) -> tuple[int, int, list[str]]:
    """Continuity and rest levels attainable at the problem's times, and why any was relaxed.

    With free times the rules are applied at the scaled times, where the search avoids the
    unattainable region itself."""
    via_level, end_level, notes = _level(goals.continuity), _level(goals.rest), []
    if goals.free_times:
        return via_level, end_level, notes
    for what, level, T, tname in (("continuity", via_level, problem["t_v"], "t_v"),
                                  ("rest", end_level, problem["t_s"], "t_s")):
        ok = level
        while ok > 0 and not _rule_holds(ok, T):
            ok -= 1
        if ok < level:
            names = (CONTINUITY if what == "continuity" else REST)
            need = "> 1" if level == 1 else "> 1.003"
            notes.append(f"{what} {names[level]} needs {tname} {need} (got {T:g}; the "
                         f"closed-form rule puts the shape at or above the pole bound): "
                         f"searched with {what} {names[ok]}")
        if what == "continuity":
            via_level = ok
        else:
            end_level = ok
    return via_level, end_level, notes


def _rule_holds(level, T) -> bool:
    if level == 1:
        return bool(np.isfinite(np.log(shapes.max_slope_log_base(T))))
    with np.errstate(all="ignore"):
        m, b = shapes.curvature_shape(T)
    return bool(T > 1.003 and np.isfinite(m) and b < pole_bound(T))


def _prepare(problem, goals):
    """What both searches start from: the checked problem, the attainable rule levels (and why
    any was relaxed), the goals searched, and the free coordinates with their bounds."""
    problem = _check_problem(problem)
    via_level, end_level, notes = _attainable(goals, problem)
    searched = replace(goals, continuity=CONTINUITY[via_level], rest=REST[end_level])
    names, bounds = _space(goals, via_level, end_level)

    def decode(X):
        return _decode(X, problem, names, via_level, end_level)

    return decode, notes, searched, names, bounds


def evaluate_one(params: dict, goals: Goals):
    """:func:`evaluate` of one design at the full sampling of
    :func:`pipeline.metrics.trajectory_metrics`: ``(values as floats, constraint row)``."""
    values, G = evaluate({k: np.array([float(v)]) for k, v in params.items()}, goals,
                         FINAL_SAMPLES, FINAL_REFINE)
    return {k: float(v[0]) for k, v in values.items()}, G[0]


def _check_problem(problem) -> dict:
    out = {}
    for k in PROBLEM_KEYS:
        v = problem.get(k)
        if v is None or isinstance(v, bool) or not np.isfinite(float(v)):
            raise ValueError(f"{k} = {v!r}: a finite number is required (the design needs "
                             "q0, via, final, t_v and t_s)")
        out[k] = float(v)
    if not 0 < out["t_v"] < out["t_s"]:
        raise ValueError(f"t_v = {out['t_v']:g}: needs 0 < t_v < t_s = {out['t_s']:g}")
    return out


def _message(G_row, names, values, goals, notes) -> str:
    parts = list(notes)
    for name, g in zip(names, G_row, strict=True):
        if g <= 0:
            continue
        if name == "trajectory":
            parts.append("no candidate gives a finite trajectory through the via point")
        elif name == "overshoot":
            parts.append(f"no overshoot: {values['overshoot']:.9g} left at the closest design")
        else:
            peak = {"v_max": "v_peak", "a_max": "a_peak", "j_max": "j_peak", "q_min": "q_min",
                    "q_max": "q_max"}[name]
            what = "reaches" if name.startswith("q_") else "peak"
            parts.append(f"{name} = {getattr(goals, name):g}: {what} {values[peak]:.9g} at the "
                         "closest design")
    return "; ".join(parts)


def design(problem: dict, goals: Goals, *, seed: int = 0, population: int = 15,
           generations: int = 100, polish: bool = True, front_size: int = 100) -> Design:
    """Shape parameters for ``problem`` (``q0, via, final, t_v, t_s``) meeting ``goals``.

    One objective: differential evolution over the free coordinates (``population`` times
    their number per generation, at most ``generations``), then a local polish
    (:func:`_polish`, derivative-free and vectorized).
    A front (``goals.pareto``): :func:`pareto_front` with ``front_size`` points.

    Raises
    ------
    ValueError
        A problem without via point, non-finite values, ``t_v`` outside ``(0, t_s)``.
    """
    if goals.pareto:
        return pareto_front(problem, goals, size=front_size, generations=generations, seed=seed)
    from scipy.optimize import NonlinearConstraint, differential_evolution

    t0 = time.perf_counter()
    decode, notes, searched, names, bounds = _prepare(problem, goals)
    objective = goals.minimize
    count = [0]

    def run(X):
        count[0] += X.shape[0]
        values, G = evaluate(decode(X), goals, margin=SEARCH_MARGIN)
        f = values[objective]
        return np.where(np.isfinite(f), f, np.inf), G

    if not names:
        x_best = np.zeros(0)
    else:
        last = {}  # scipy asks for the constraints, then the objective, of one population

        def cached(Xt):  # scipy: x of shape (d, S)
            Xt = np.asarray(Xt)
            if "X" not in last or last["X"].shape != Xt.shape or not np.array_equal(last["X"], Xt):
                last["X"], (last["f"], last["G"]) = Xt.copy(), run(np.atleast_2d(Xt.T))
            return last["f"], last["G"]

        def fun(Xt):
            return cached(Xt)[0]

        def con(Xt):
            return cached(Xt)[1].T

        res = differential_evolution(
            fun, bounds, constraints=NonlinearConstraint(con, -np.inf, 0.0), seed=seed,
            popsize=population, maxiter=generations, tol=1e-6, polish=False, init="sobol",
            vectorized=True, updating="deferred")
        x_best = res.x
        f0, G0 = run(x_best[None, :])
        if polish and _violation(G0)[0] == 0 and np.isfinite(f0[0]):
            x_best = _polish(run, x_best, f0[0], np.array(bounds, float).T, seed)
    best = {k: float(v[0]) for k, v in decode(x_best[None, :]).items()}
    values, G = evaluate_one(best, goals)
    count[0] += 1
    feasible = _violation(G[None, :])[0] <= 0 and not notes
    message = "" if feasible else _message(G, constraint_names(goals), values, goals, notes)
    return Design(status="optimal" if feasible else "infeasible", message=message, best=best,
                  values=values, evaluations=count[0], seconds=time.perf_counter() - t0,
                  goals=searched)


def _polish(run, x, f, bounds, seed, rounds=60):
    """Local polish of a feasible point: a compass search with random directions, each round
    one vectorized batch; a step that finds no feasible improvement halves the radius."""
    lo, hi = bounds
    h = 0.02 * (hi - lo)
    d = x.size
    rng = np.random.default_rng(seed)
    compass = np.vstack([np.eye(d), -np.eye(d)])
    for _ in range(rounds):
        steps = np.vstack([compass, rng.standard_normal((4 * d, d))]) * h
        cand = np.clip(x + steps, lo, hi)
        fc, G = run(cand)
        fc = np.where(_violation(G) > 0, np.inf, fc)
        j = int(np.argmin(fc))
        if fc[j] < f:
            x, f = cand[j], fc[j]
        else:
            h = h / 2
            if np.all(h <= 1e-9 * (hi - lo)):
                break
    return x


def non_dominated(F) -> np.ndarray:
    """Mask of the rows of ``F`` (K, k) that no other row dominates (all <=, one <); minimised.

    Rows with NaN are dominated; of repeated rows the first is kept.
    """
    F = np.asarray(F, float)
    K = F.shape[0]
    keep = ~np.isnan(F).any(axis=1)
    for i in np.flatnonzero(keep):
        if not keep[i]:
            continue
        le = np.all(F <= F[i], axis=1) & keep
        dominates = le & np.any(F < F[i], axis=1)
        same = le & np.all(F == F[i], axis=1)
        same[: i + 1] = False
        if dominates.any():
            keep[i] = False
        keep &= ~same
    return keep[:K]


def pareto_front(problem: dict, goals: Goals, *, size: int = 100, generations: int = 100,
                 seed: int = 0) -> Design:
    """Non-dominated designs for the two or three objectives of ``goals.pareto`` (NSGA-II).

    The front holds only feasible designs (hard constraints as in :func:`design`); when no
    feasible design is found the status is ``"infeasible"`` and the front holds the least
    violating ones.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    t0 = time.perf_counter()
    if not goals.pareto:
        raise ValueError("pareto_front needs goals.pareto (two or three objectives)")
    decode, notes, searched, names, bounds = _prepare(problem, goals)
    objs, cnames = list(goals.pareto), constraint_names(goals)
    count = [0]

    def run(X):
        count[0] += X.shape[0]
        p = decode(X)
        values, G = evaluate(p, goals, margin=SEARCH_MARGIN)
        F = np.stack([values[k] for k in objs], axis=1)
        return p, values, np.where(np.isfinite(F), F, 1e300), G

    if names:
        lo, hi = np.array(bounds).T

        class _Shape(Problem):
            def __init__(self):
                super().__init__(n_var=len(names), n_obj=len(objs), n_ieq_constr=len(cnames),
                                 xl=lo, xu=hi)

            def _evaluate(self, X, out, *args, **kwargs):
                _, _, out["F"], out["G"] = run(X)

        res = minimize(_Shape(), NSGA2(pop_size=size), ("n_gen", generations), seed=seed,
                       verbose=False)
        X = res.pop.get("X")
    else:
        X = np.zeros((1, 0))
    p, values, F, G = run(X)
    viol = _violation(G)
    feasible = viol <= 0
    pick = feasible if feasible.any() else viol <= viol.min()
    keep = np.flatnonzero(pick)[non_dominated(F[pick])]
    keep = keep[np.argsort(F[keep, 0], kind="stable")]
    front = pd.DataFrame({k: p[k][keep] for k in (*PROBLEM_KEYS, *SHAPE_KEYS)})
    for k in dict.fromkeys([*objs, "overshoot", "j_peak", "a_peak", "v_peak", "da_tv", "dj_tv"]):
        front[k] = values[k][keep]
    front["violation"] = viol[keep]
    best = {k: float(front[k].iloc[0]) for k in (*PROBLEM_KEYS, *SHAPE_KEYS)}
    bv, bG = evaluate_one(best, goals)
    ok = bool(feasible.any()) and not notes
    message = "" if ok else _message(bG if not feasible.any() else np.minimum(bG, 0),
                                     cnames, bv, goals, notes)
    return Design(status="optimal" if ok else "infeasible", message=message, best=best,
                  values=bv, front=front.reset_index(drop=True), evaluations=count[0],
                  seconds=time.perf_counter() - t0, goals=searched)
