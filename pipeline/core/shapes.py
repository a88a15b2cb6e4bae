"""Closed-form shape rules (``docs/model.md``, "Shape conditions in closed form").

For one homotopy term of duration ``T`` and shape ``(m, b)``, the unit step P satisfies at t = T
(where ``g_T(T) = T``, ``g_T'(T) = 1 - 1/T``, ``g_T''(T) = 2/T**2``):

- zero slope, ``P'(T) = 0``, iff ``m**b = m**T / T``, i.e. ``b = T - log_m T``;
- zero slope and curvature, ``P'(T) = P''(T) = 0`` (needs ``T > 1``), iff
  ``m = exp(2/(T - 1))`` and ``b = T - (T - 1) ln(T) / 2``.

Applied to the via term (``T = t_v``, shape ``(n_v, a_v)``) these make the trajectory C1 or C2
at ``t_v``: the jumps there are ``-V'``, ``-V''`` (left limits).  Applied to the end term
(``T = t_s``, shape ``(n, a)``) they give rest at ``t_s``: ``v = 0`` or ``v = a = 0``.

Study files name these rules: ``a_v = "c1"``, ``n_v = a_v = "c2"``, ``a = "rest"``,
``n = a = "rest2"``.  With ``k`` via points each term has its own rule: continuity at ``t_i``
depends on term ``i`` alone (docs/model.md, "13. Several via points"; :func:`via_shapes`).
``T`` is always the model's time: with a time unit ``u`` the callers pass ``t_v / u``, ``t_s / u``
(docs/model.md, "15. Time scale"), so C1 needs ``u < t_v``, C2 ``u < t_v / 1.003``, rest ``u < t_s``.
"""

from __future__ import annotations

import math

import numpy as np

from .domain import DomainError, pole_bound

__all__ = [
    "zero_slope_shape",
    "zero_curvature_shape",
    "c1_a_v",
    "c2_via_shape",
    "rest_a",
    "rest2_shape",
    "RULES",
    "RULE_SHAPES",
    "slope_shape",
    "curvature_shape",
    "max_slope_log_base",
    "term_shape",
    "via_shapes",
]


def slope_shape(T, m):
    """Vectorized zero-slope shape ``b = T - ln T / ln m`` (no domain check)."""
    T, m = np.asarray(T, float), np.asarray(m, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return T - np.log(T) / np.log(m)


def curvature_shape(T):
    """Vectorized zero-slope-and-curvature ``(m, b)``; NaN where ``T <= 1`` (no domain check)."""
    T = np.asarray(T, float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        m = np.where(T > 1, np.exp(2.0 / (T - 1.0)), np.nan)
        return m, np.where(T > 1, T - (T - 1.0) * np.log(T) / 2.0, np.nan)


def max_slope_log_base(T, margin=0.0):
    """``ln m`` below which the zero-slope shape stays ``margin`` below the pole bound:
    ``ln T / ((sqrt T - 1)**2 + margin)``.

    ``T - ln T / ln m < 2 sqrt(T) - 1 - margin`` iff ``ln m < ln T / ((sqrt(T) - 1)**2 + margin)``
    for ``T > 1``; for ``T <= 1`` no base works (NaN).
    """
    T = np.asarray(T, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(T > 1, np.log(T) / ((np.sqrt(T) - 1.0) ** 2 + margin), np.nan)


def _checked(name: str, value: float, T: float, why: str) -> float:
    bound = float(pole_bound(T))
    if not value < bound:
        raise DomainError(name, value, f"{why} gives {name} = {value:.6g}, at or above the pole "
                          f"bound {bound:.6g} for T = {T:g} (needs T > 1)")
    return value


def zero_slope_shape(T: float, m: float, names=("b", "T", "m")) -> float:
    """``b = T - log_m T``: the shape that gives ``P'(T) = 0``; checked against the pole bound.

    ``names`` are the parameter names used in errors (e.g. ``("a_v", "t_v", "n_v")``).
    """
    bname, tname, mname = names
    if not (math.isfinite(T) and T > 0):
        raise DomainError(tname, T, f"{tname} > 0")
    if not (math.isfinite(m) and m > 1):
        raise DomainError(mname, m, f"{mname} > 1")
    return _checked(bname, T - math.log(T) / math.log(m), T, "the zero-slope rule")


def zero_curvature_shape(T: float, names=("b", "T", "m")) -> tuple[float, float]:
    """``(m, b) = (exp(2/(T-1)), T - (T-1) ln(T)/2)``: ``P'(T) = P''(T) = 0``; needs ``T > 1``."""
    bname, tname, mname = names
    if not (math.isfinite(T) and T > 1):
        raise DomainError(tname, T, f"the zero-curvature rule needs {tname} > 1")
    exponent = 2.0 / (T - 1.0)
    if exponent > 700.0:
        raise DomainError(tname, T, f"the zero-curvature rule gives {mname} = exp({exponent:.4g})"
                          f", beyond float range: needs {tname} > 1.003")
    b = _checked(bname, T - (T - 1.0) * math.log(T) / 2.0, T, "the zero-curvature rule")
    return math.exp(exponent), b


def c1_a_v(t_v: float, n_v: float) -> float:
    """``a_v`` that makes the trajectory C1 at ``t_v`` (Figure 8: 1.5 - log_1.91 1.5 = 0.8734)."""
    return zero_slope_shape(t_v, n_v, ("a_v", "t_v", "n_v"))


def c2_via_shape(t_v: float) -> tuple[float, float]:
    """``(n_v, a_v)`` that make the trajectory C2 at ``t_v``."""
    return zero_curvature_shape(t_v, ("a_v", "t_v", "n_v"))


def rest_a(t_s: float, n: float) -> float:
    """``a`` that gives zero final velocity at ``t_s``."""
    return zero_slope_shape(t_s, n, ("a", "t_s", "n"))


def rest2_shape(t_s: float) -> tuple[float, float]:
    """``(n, a)`` that give zero final velocity and acceleration at ``t_s``."""
    return zero_curvature_shape(t_s, ("a", "t_s", "n"))


#: rule -> (the parameters it sets, a function of the case's inputs giving their values)
RULE_SHAPES = {
    "c1": (("a_v",), lambda v: (c1_a_v(v["t_v"], v["n_v"]),)),
    "c2": (("n_v", "a_v"), lambda v: c2_via_shape(v["t_v"])),
    "rest": (("a",), lambda v: (rest_a(v["t_s"], v["n"]),)),
    "rest2": (("n", "a"), lambda v: rest2_shape(v["t_s"])),
}

#: Rule names accepted in study files, per parameter.
RULES = {
    "a_v": ("c1", "c2"),
    "n_v": ("c2",),
    "a": ("rest", "rest2"),
    "n": ("rest2",),
}


#: The rule of one term: (the rule that sets ``b`` alone, the rule that sets ``m`` and ``b``).
_TERM_RULES = {"via": ("c1", "c2"), "end": ("rest", "rest2")}


def term_shape(T, m, b, names=("b", "T", "m"), kind: str = "via") -> tuple[float, float]:
    """``(m, b)`` of one term with its rule applied: ``b = "c1"`` (``"rest"`` for the end term)
    is the zero-slope shape for the given ``m``; ``b = "c2"`` (``"rest2"``) sets both, and ``m``
    must then name the same rule or be None.  Numbers pass unchanged (no domain check)."""
    bname, tname, mname = names
    slope, curvature = _TERM_RULES[kind]
    if isinstance(m, str) and m != curvature:
        raise DomainError(mname, m, f"a number > 1 or {curvature!r} (with {bname} = {curvature!r})")
    if isinstance(b, str):
        if b == slope:
            if m is None or isinstance(m, str):
                raise DomainError(mname, m, f"a number > 1: the {slope!r} rule of {bname} needs the base")
            return m, zero_slope_shape(T, m, names)
        if b == curvature:
            if not (m is None or m == curvature):
                raise DomainError(mname, m, f"{curvature!r} or omitted: the {curvature!r} rule of {bname} "
                                            f"sets {mname} too")
            return zero_curvature_shape(T, names)
        raise DomainError(bname, b, f"a number or one of {slope!r}, {curvature!r}")
    if isinstance(m, str):
        raise DomainError(mname, m, f"a number > 1: {curvature!r} goes with {bname} = {curvature!r}")
    return m, b


def via_shapes(t_v, n_v, a_v) -> tuple[list, list]:
    """The shapes of ``k`` via terms, rules applied per term (:func:`term_shape`, names
    ``a_v[j]``): ``n_v`` and ``a_v`` are one value for every via point or a sequence of ``k``.
    Returns ``(n_v, a_v)`` as lists of ``k``."""
    k = len(t_v)
    out = []
    for name, v in (("n_v", n_v), ("a_v", a_v)):
        if np.ndim(v) == 0:
            v = [v] * k
        if len(v) != k:
            raise DomainError(name, v, f"one value for all or a sequence of k = {k} (t_v has {k})")
        out.append(list(v))
    pairs = [term_shape(t_v[j], out[0][j], out[1][j], (f"a_v[{j}]", f"t_v[{j}]", f"n_v[{j}]"))
             if isinstance(out[1][j], str) or isinstance(out[0][j], str) else (out[0][j], out[1][j])
             for j in range(k)]
    return [m for m, _ in pairs], [b for _, b in pairs]
