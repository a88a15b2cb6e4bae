"""The validity domain of the IOSTV-HF model and the errors raised outside it.

The trajectory is finite on ``[0, t_s]`` iff ``n, n_v > 1``, ``0 < t_v < t_s`` and the shape
parameters stay below the pole bound of their term (``docs/model.md``, "Validity domain"):

    a < pole_bound(t_s),    a_v < pole_bound(t_v),

where ``pole_bound(T) = min over (0, T] of g_T(t) = t + T/t - 1``, i.e. ``2 sqrt(T) - 1`` for
``T >= 1`` and ``T`` for ``T < 1``.  Proposition 1's ``a < t_s, a_v < t_v`` is not enough.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import DomainError, InfeasibleError

__all__ = [
    "INPUTS",
    "WAYPOINTS",
    "SHAPES",
    "VIA_INPUTS",
    "DomainError",
    "InfeasibleError",
    "pole_bound",
    "check_point_to_point",
    "check_via",
    "domain_violations",
    "in_domain",
    "check_batch",
]

#: The model's nine inputs, in the article's names and this order everywhere (results tables,
#: batches, studies): waypoints ``q0 -> via (theta_v) -> final (S_f)`` at ``0, t_v, t_s`` and the
#: shapes ``(n, a)`` of the end term and ``(n_v, a_v)`` of the via term.
INPUTS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")
#: The waypoints and their times: what a design problem fixes.
WAYPOINTS = ("q0", "via", "final", "t_v", "t_s")
#: The shape parameters: what a design searches (and the closed-form rules set).
SHAPES = ("n", "a", "n_v", "a_v")
#: Inputs that only a via-point trajectory has (NaN / None for point to point).
VIA_INPUTS = ("via", "t_v", "n_v", "a_v")


def pole_bound(T):
    """Smallest value of ``g_T(t) = t + T/t - 1`` on ``(0, T]``: the shape parameter must stay below.

    ``2 sqrt(T) - 1`` for ``T >= 1`` (minimum at ``t = sqrt(T)``), ``T`` for ``T < 1``
    (minimum at ``t = T``).  Works on scalars and arrays.
    """
    T = np.asarray(T, dtype=float)
    with np.errstate(invalid="ignore"):
        out = np.where(T >= 1.0, 2.0 * np.sqrt(np.maximum(T, 0.0)) - 1.0, T)
    return out[()] if out.ndim == 0 else out


def in_domain(p: dict) -> np.ndarray:
    """Vectorized domain test of arrays of cases (a dict of :data:`INPUTS`, shape ``(N,)``).

    ``via = NaN`` marks a point-to-point case, whose via inputs are not checked.  True where the
    case is finite on ``[0, t_s]``; :func:`domain_violations` says why a case is not.
    """
    p = {k: np.asarray(p[k], float) for k in INPUTS}
    via = ~np.isnan(p["via"])
    with np.errstate(invalid="ignore"):
        end = (np.isfinite(np.stack([p[k] for k in ("q0", "final", "t_s", "n", "a")])).all(0)
               & (p["t_s"] > 0) & (p["n"] > 1) & (p["a"] < pole_bound(p["t_s"])))
        term = (np.isfinite(np.stack([p[k] for k in VIA_INPUTS])).all(0)
                & (p["t_v"] > 0) & (p["t_v"] < p["t_s"]) & (p["n_v"] > 1)
                & (p["a_v"] < pole_bound(p["t_v"])))
    return end & (term | ~via)


def check_batch(p: dict) -> None:
    """Raise the first bad case's first :class:`DomainError` (arrays of cases, as :func:`in_domain`)."""
    bad = np.flatnonzero(~in_domain(p))
    if not bad.size:
        return
    k = bad[0]
    row = {key: float(np.asarray(p[key], float)[k]) for key in INPUTS}
    if np.isnan(row["via"]):
        row.update(dict.fromkeys(VIA_INPUTS))
    errors = domain_violations(**row)
    raise errors[0] if errors else DomainError("via", row["via"], "a finite real number")


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise DomainError(name, value, "a finite real number is required")
    v = float(value)
    if not math.isfinite(v):
        raise DomainError(name, value, "a finite real number is required")
    return v


def domain_violations(
    q0, final, t_s, n, a, via=None, t_v=None, n_v=None, a_v=None
) -> list[DomainError]:
    """Every domain violation of one parameter set, in a stable order (no exception raised).

    ``via is None`` means a point-to-point trajectory; then ``t_v``, ``n_v`` and ``a_v`` are
    ignored.  Used by :func:`check_via`/:func:`check_point_to_point` and by study validation,
    which reports all problems at once.
    """
    errors: list[DomainError] = []

    def finite(name, value):
        try:
            return _finite(name, value)
        except DomainError as err:
            errors.append(err)
            return None

    q0 = finite("q0", q0)
    final = finite("final", final)
    t_s = finite("t_s", t_s)
    n = finite("n", n)
    a = finite("a", a)
    if t_s is not None and t_s <= 0:
        errors.append(DomainError("t_s", t_s, "t_s > 0"))
        t_s = None
    if n is not None and n <= 1:
        errors.append(DomainError("n", n, "n > 1"))
    if a is not None and t_s is not None and not a < pole_bound(t_s):
        errors.append(
            DomainError(
                "a", a, f"a < {float(pole_bound(t_s)):.6g} (the pole bound for t_s = {t_s:g})"
            )
        )
    if via is None:
        return errors
    finite("via", via)
    t_v = finite("t_v", t_v)
    n_v = finite("n_v", n_v)
    a_v = finite("a_v", a_v)
    if t_v is not None:
        if t_v <= 0 or (t_s is not None and t_v >= t_s):
            bound = f"{t_s:g}" if t_s is not None else "t_s"
            errors.append(DomainError("t_v", t_v, f"0 < t_v < t_s = {bound}"))
            t_v = None
    if n_v is not None and n_v <= 1:
        errors.append(DomainError("n_v", n_v, "n_v > 1"))
    if a_v is not None and t_v is not None and not a_v < pole_bound(t_v):
        errors.append(
            DomainError(
                "a_v",
                a_v,
                f"a_v < {float(pole_bound(t_v)):.6g} (the pole bound for t_v = {t_v:g})",
            )
        )
    return errors


def check_point_to_point(q0, final, t_s, n, a) -> None:
    """Raise the first :class:`DomainError` of a point-to-point parameter set."""
    errors = domain_violations(q0, final, t_s, n, a)
    if errors:
        raise errors[0]


def check_via(q0, via, final, t_v, t_s, n, a, n_v, a_v) -> None:
    """Raise the first :class:`DomainError` of a via-point parameter set."""
    errors = domain_violations(q0, final, t_s, n, a, via=via, t_v=t_v, n_v=n_v, a_v=a_v)
    if errors:
        raise errors[0]
