"""Solved cases as sampled paths ``q(s)``, ``s = t / t_s``, with exact ``dq/ds``.

The path-following baselines (toppra on the same path, the exact 1-DOF optimum, toppra's
multi-DOF retiming of a joint-space motion) take a trajectory's geometry, not its timing.  The
time ``t_v`` is sampled twice, as its left and its right limit, so that a velocity jump at the
via point is a kink of the path (``docs/model.md``, "Left and right limits at t_v"); with ``k``
via points every ``t_i`` is (the knots ``0, t_1, .., t_k, t_s``: left limits at an interval's
end, right limits at its start, as :func:`pipeline.core.metrics.multi_via_metrics` takes them).
"""

from __future__ import annotations

import numpy as np

from .domain import INPUTS
from .solvers import BatchSolution, solve_batch

__all__ = ["PATH_SAMPLES", "via_sides", "sampled_path", "case_path", "joint_inputs", "joint_path"]

#: Samples of ``[0, t_s]`` in a path (``t_v`` added twice).
PATH_SAMPLES = 1001


def via_sides(t, t_v) -> list:
    """``(side, times)`` pieces of the sorted samples ``t`` with every via time ``t_v`` (one or
    ``k``) twice: the left limit at the end of a piece, the right limit at the start of the next
    (a velocity jump is a kink of the path)."""
    knots = np.atleast_1d(t_v)
    sides = [("left", np.append(t[t < knots[0]], knots[0]))]
    for lo, hi in zip(knots[:-1], knots[1:], strict=True):  # one via point: none
        sides += [("right", np.insert(t[(t > lo) & (t < hi)], 0, lo)), ("left", np.array([hi]))]
    return sides + [("right", np.insert(t[t > knots[-1]], 0, knots[-1]))]


def sampled_path(b: BatchSolution, samples: int = PATH_SAMPLES):
    """The paths of ``K`` solved cases that share ``t_v`` and ``t_s`` (the joints of a motion,
    or one case; ``k`` via points: every ``t_i``): ``s`` (M,), ``Q`` and ``dQ/ds`` (K, M)."""
    t_s = float(b.inputs["t_s"][0])
    t_v = np.atleast_1d(np.asarray(b.inputs["t_v"][0], float))
    t = np.linspace(0.0, t_s, samples)
    sides = via_sides(t, t_v) if np.isfinite(t_v[0]) else [("left", t)]
    K = b.S_v.shape[0]
    parts = [b.profiles(np.broadcast_to(tt, (K, tt.size)), side, order=1) for side, tt in sides]
    s = np.concatenate([tt for _, tt in sides]) / t_s
    Q = np.concatenate([p[0] for p in parts], axis=1)
    dQ = np.concatenate([p[1] for p in parts], axis=1) * t_s
    return s, Q, dQ


def case_path(b: BatchSolution, i: int, samples: int = PATH_SAMPLES):
    """Case ``i`` of a batch as a path: ``s``, ``q`` and ``dq/ds``, each (M,)."""
    s, Q, dQ = sampled_path(b.subset(slice(i, i + 1)), samples)
    return s, Q[0], dQ[0]


def joint_inputs(params, t_v, t_s: float, time_unit: float | None = None) -> dict:
    """The :func:`pipeline.core.solvers.solve_batch` inputs of a motion's joints (dicts of
    :data:`INPUTS`) at the shared ``t_v`` (one time, or ``k``) and ``t_s``; with ``time_unit``
    (seconds per model time unit, docs/model.md "15. Time scale") where it is given."""
    inputs = {k: np.array([p[k] for p in params], float) for k in INPUTS}
    inputs["t_v"][:], inputs["t_s"][:] = t_v, t_s
    if time_unit is not None:
        inputs["time_unit"] = np.full(len(params), float(time_unit))
    return inputs


def joint_path(params, t_v: float, t_s: float, samples: int = PATH_SAMPLES,
               time_unit: float | None = None):
    """A motion's joint-space path from each joint's model inputs (dicts of :data:`INPUTS`,
    sharing ``t_v``, ``t_s`` and ``time_unit``): ``s`` (M,), ``Q`` and ``dQ/ds`` (dof, M); the
    path is the same at any unit, ``dQ/ds = t_s dQ/dt`` in seconds."""
    return sampled_path(solve_batch(joint_inputs(params, t_v, t_s, time_unit)), samples)
