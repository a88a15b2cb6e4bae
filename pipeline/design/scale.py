"""Designs at any time scale: the unit tied to the duration (docs/model.md, "15.1 Designs at any
time scale").

With ``time_unit = "scale"`` the problem's times ``t_v0, t_s0`` are the model's and the motion
runs at ``t_v = lambda t_v0``, ``t_s = lambda t_s0`` with ``time_unit = lambda``: every model
time is fixed, so the shape, the rules (C1, C2, rest) and the domain do not depend on
``lambda``, and the k-th derivative's peaks are the model's divided by ``lambda^k`` (section 15).
The shortest duration of a shape under ``|v|, |a|, |j|`` limits is then closed form,

    lambda* = max(v_peak / v_max, sqrt(a_peak / a_max), cbrt(j_peak / j_max))      (15.1a)

(the model's peaks, over the joints of a motion), and the shortest motion is the shape that
minimises ``lambda*``: a search over the shapes alone, no time coordinate.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..core.domain import T_MAX, T_MIN
from .goals import Goals

__all__ = ["SCALE", "fixed_unit", "shortest_scale", "at_scale", "domain_scale", "unlimited"]

#: The ``time_unit`` of a problem whose unit scales with its duration.
SCALE = "scale"

#: Each limit, the peak it bounds and the derivative's order k (peaks scale as 1 / lambda^k).
_ORDERS = (("v_max", "v_peak", 1), ("a_max", "a_peak", 2), ("j_max", "j_peak", 3))


def fixed_unit(problem) -> float:
    """A problem's numeric ``time_unit``; 1 without one, and for ``"scale"`` (its times are then
    the model's)."""
    u = problem.get("time_unit", 1.0)
    return 1.0 if isinstance(u, str) else u


def shortest_scale(values: dict, goals: Goals) -> np.ndarray:
    """``lambda*`` (15.1a) of designs from their model-time peaks ``values`` (arrays (K,)):
    the smallest scale at which every limit of ``goals`` holds, one of them exactly; NaN where a
    peak is NaN (no trajectory)."""
    out = None
    for limit, peak, k in _ORDERS:
        bound = getattr(goals, limit)
        if math.isfinite(bound):
            lam = np.cbrt(values[peak] / bound) if k == 3 else (values[peak] / bound) ** (1.0 / k)
            out = lam if out is None else np.maximum(out, lam)  # NaN stays NaN
    return out


def at_scale(params: dict, lam: float) -> dict:
    """A design's model inputs at scale ``lam``: ``t_v, t_s`` times ``lam`` and ``time_unit =
    lam`` (the same shapes and model times; ``t_v`` a list for ``k`` via points)."""
    out = dict(params)
    out["t_s"] = float(params["t_s"]) * lam
    t_v = params["t_v"]
    out["t_v"] = [float(x) * lam for x in t_v] if isinstance(t_v, list) else float(t_v) * lam
    out["time_unit"] = float(lam)
    return out


def domain_scale(params: dict, lam: float) -> tuple[float, str]:
    """``lam`` kept where the scaled times stay in the numerical domain (``T_MIN <= t_v``,
    ``t_s <= T_MAX``), and why it moved: ``(scale, note)``.

    A limit so tight (or so loose) that ``lambda*`` puts ``t_s`` beyond ``T_MAX`` (``t_v`` below
    ``T_MIN``) has no motion in the domain: the largest (smallest) scale inside is used, with a
    note for the too-tight side (the design is infeasible: the limits are not met there); the
    too-loose side meets them at the smallest scale the domain allows. NaN (no trajectory): 1."""
    if not (math.isfinite(lam) and lam > 0):
        return 1.0, ""
    t_v = params["t_v"]
    first = float(min(t_v)) if isinstance(t_v, list) else float(t_v)
    t_s = float(params["t_s"])
    hi, lo = T_MAX / t_s, T_MIN / first
    if lam > hi:
        return hi, (f'time_unit = "scale": the limits need a scale of {lam:.6g} (t_s = '
                    f"{lam * t_s:.6g} s), beyond the numerical domain (t_s <= {T_MAX:g} s): "
                    f"designed at {hi:.6g}")
    return max(lam, lo), ""


def unlimited(goals: Goals) -> Goals:
    """The goals a scaled search measures shapes by: no limits (met by ``lambda*`` itself), so
    only the scale-free goals (overshoot, position range) constrain the shape."""
    return replace(goals, v_max=math.inf, a_max=math.inf, j_max=math.inf, minimize="j_peak",
                   pareto=())
