"""The validity domain of the IOSTV-HF model and the errors raised outside it.

The trajectory is finite on ``[0, t_s]`` iff ``n, n_v > 1``, ``0 < t_v < t_s`` and the shape
parameters stay below the pole bound of their term (MODEL.md, "Validity domain"):

    a < pole_bound(t_s),    a_v < pole_bound(t_v),

where ``pole_bound(T) = min over (0, T] of g_T(t) = t + T/t - 1``, i.e. ``2 sqrt(T) - 1`` for
``T >= 1`` and ``T`` for ``T < 1``.  Proposition 1's ``a < t_s, a_v < t_v`` is not enough.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DomainError",
    "InfeasibleError",
    "pole_bound",
    "check_point_to_point",
    "check_via",
    "domain_violations",
]


class DomainError(ValueError):
    """An input outside the model's validity domain.

    Attributes
    ----------
    parameter : str
        The offending parameter's name (``"n"``, ``"a_v"``, ...).
    value : object
        The value given.
    allowed : str
        A human-readable statement of the allowed range.
    """

    def __init__(self, parameter: str, value, allowed: str):
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        super().__init__(f"{parameter} = {_fmt(value)} is outside the domain: {allowed}")


class InfeasibleError(ValueError):
    """A valid input with no via-point solution (r = 1 and via != final)."""


def _fmt(value) -> str:
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return repr(value)


def pole_bound(T):
    """Smallest value of ``g_T(t) = t + T/t - 1`` on ``(0, T]``: the shape parameter must stay below.

    ``2 sqrt(T) - 1`` for ``T >= 1`` (minimum at ``t = sqrt(T)``), ``T`` for ``T < 1``
    (minimum at ``t = T``).  Works on scalars and arrays.
    """
    T = np.asarray(T, dtype=float)
    with np.errstate(invalid="ignore"):
        out = np.where(T >= 1.0, 2.0 * np.sqrt(np.maximum(T, 0.0)) - 1.0, T)
    return out[()] if out.ndim == 0 else out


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
