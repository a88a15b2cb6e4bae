"""One optimum: :func:`design` finds the shape parameters that meet the goals and minimise one
objective.

The closed-form rules fix what the goals fix (:mod:`pipeline.design.space`); the free
coordinates are searched with :func:`scipy.optimize.differential_evolution` (vectorized over the
population, feasibility rules for the hard constraints), then polished by a vectorized compass
search (no finite differences).  Goals with a front go to :func:`pipeline.design.front.pareto_front`.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from .evaluation import SEARCH_MARGIN, constraint_names, evaluate, evaluate_one, search_metrics, violation
from .front import pareto_front
from .goals import Goals
from .result import Design, violation_message
from .scale import SCALE, at_scale, domain_scale, shortest_scale, unlimited
from .space import check_search, prepare
from .vias import row

__all__ = ["design"]

#: Polish rounds evaluated per batch (:func:`_polish`).
_AHEAD = 4
#: Above this a scaled search ranks ``lambda*`` by its logarithm (:func:`_compressed`).
_HUGE = 1e100


def design(problem: dict, goals: Goals, *, seed: int = 0, population: int = 15,
           generations: int = 100, polish: bool = True, front_size: int = 100) -> Design:
    """Shape parameters for ``problem`` (``q0, via, final, t_v, t_s``) meeting ``goals``;
    ``via`` and ``t_v`` may be sequences of ``k`` via points (every term's shape is searched,
    the continuity goal holds at every via time; ``best`` then has lists for the via inputs).

    One objective: differential evolution over the free coordinates (``population`` times
    their number per generation, at most ``generations``), then a local polish
    (:func:`_polish`, derivative-free and vectorized).  ``problem["time_unit"]``: a number (the
    model in ``t / time_unit``), or ``"scale"`` with ``minimize = "t_s"``: the shapes at the
    problem's (model) times minimising the closed-form ``lambda*``, ``best`` at that scale
    (:mod:`pipeline.design.scale`).
    A front (``goals.pareto``): :func:`pipeline.design.front.pareto_front` with ``front_size``
    points.

    Raises
    ------
    DesignError
        A problem without via point, non-finite values, ``t_v`` outside ``(0, t_s)``, search
        options out of range (:func:`pipeline.design.space.check_search`).
    """
    check_search(seed=seed, population=population, generations=generations,
                 front_size=front_size)
    if goals.pareto:
        return pareto_front(problem, goals, size=front_size, generations=generations, seed=seed)
    t0 = time.perf_counter()
    decode, notes, searched, names, bounds = prepare(problem, goals)
    objective = goals.minimize
    scaled = problem.get("time_unit") == SCALE
    measured = unlimited(goals) if scaled else goals  # scaled: the limits hold at lambda*
    count = [0]
    targets = search_metrics(measured, goals if scaled else None)

    def run(X):
        count[0] += X.shape[0]
        values, G = evaluate(decode(X), measured, margin=SEARCH_MARGIN, targets=targets)
        f = _compressed(shortest_scale(values, goals)) if scaled else values[objective]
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
        if polish and violation(G0)[0] == 0 and np.isfinite(f0[0]):
            x_best = _polish(run, x_best, f0[0], np.array(bounds, float).T, seed)
    best = row(decode(x_best[None, :]), 0)
    if scaled:  # lambda* of the full-sampling peaks: the binding limit holds to rounding
        lam, note = domain_scale(best, float(shortest_scale(evaluate_one(best, measured)[0], goals)))
        best = at_scale(best, lam)
        notes = [*notes, note] if note else notes
        count[0] += 1
    values, G = evaluate_one(best, goals)
    count[0] += 1
    feasible = violation(G[None, :])[0] <= 0 and not notes
    message = "" if feasible else violation_message(G, constraint_names(goals), values, goals,
                                                    notes)
    return Design(status="optimal" if feasible else "infeasible", message=message, best=best,
                  values=values, evaluations=count[0], seconds=time.perf_counter() - t0,
                  goals=searched)


def _compressed(lam):
    """``lambda*`` as the search ranks it: itself up to ``_HUGE``, logarithmic above (the same
    order; a limit of 1e-300 asks for ~1e300, whose square overflows in the search's spread of
    the population; every scale inside the numerical domain is below 1e12)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lam > _HUGE, _HUGE * (1.0 + np.log(lam / _HUGE)), lam)


def _polish(run, x, f, bounds, seed, rounds=60, ahead=_AHEAD):
    """Local polish of a feasible point: a compass search with random directions; a step that
    finds no feasible improvement halves the radius.

    The rounds are evaluated ``ahead`` at a time in one vectorized batch, each assuming that
    the ones before it fail (their radii halving, their random directions drawn in order): the
    first round that improves is taken and the later ones are dropped, so the path is that of
    one batch per round, with fewer, larger batches (the per-batch cost dominates small ones).
    """
    lo, hi = bounds
    h = 0.02 * (hi - lo)
    d = x.size
    rng = np.random.default_rng(seed)
    compass = np.vstack([np.eye(d), -np.eye(d)])
    normals = [rng.standard_normal((4 * d, d)) for _ in range(rounds)]  # the draws of each round
    done = 1e-9 * (hi - lo)
    r = 0
    while r < rounds:
        radii = [h]  # the rounds of this batch, each after the failure of the one before
        while len(radii) < ahead and r + len(radii) < rounds and not np.all(radii[-1] / 2 <= done):
            radii.append(radii[-1] / 2)
        cand = np.vstack([np.clip(x + np.vstack([compass, normals[r + i]]) * hr, lo, hi)
                          for i, hr in enumerate(radii)])
        fc, G = run(cand)
        fc = np.where(violation(G) > 0, np.inf, fc).reshape(len(radii), -1)
        cand = cand.reshape(len(radii), -1, d)
        for i in range(len(radii)):
            r += 1
            j = int(np.argmin(fc[i]))
            if fc[i, j] < f:
                x, f, h = cand[i, j], fc[i, j], radii[i]
                break
            h = radii[i] / 2
            if np.all(h <= done):
                return x
    return x
