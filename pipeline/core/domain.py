"""The validity domain of the IOSTV-HF model and the errors raised outside it.

The trajectory is finite on ``[0, t_s]`` iff ``n, n_v > 1``, ``0 < t_v < t_s`` and the shape
parameters stay below the pole bound of their term (``docs/model.md``, "Validity domain"):

    a < pole_bound(t_s),    a_v < pole_bound(t_v),

where ``pole_bound(T) = min over (0, T] of g_T(t) = t + T/t - 1``, i.e. ``2 sqrt(T) - 1`` for
``T >= 1`` and ``T`` for ``T < 1``.  Proposition 1's ``a < t_s, a_v < t_v`` is not enough.

The numerical domain (``docs/model.md``, "Numerical domain", measured) narrows it to what float64
solves and samples reliably: times in ``[T_MIN, T_MAX]``, positions up to ``Q_MAX``, each
waypoint move either zero or at least ``MOVE_MIN`` times the largest position, and shapes at
least ``POLE_MARGIN * max(1, T)`` below their pole bound.

With a ``time_unit`` ``u`` (seconds per model time unit, docs/model.md "15. Time scale") the
model runs in ``tau = t / u``: the pole bounds apply to the model times ``t_v / u``, ``t_s / u``,
and both the given times and the model times must lie in ``[T_MIN, T_MAX]``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DomainError, InfeasibleError

__all__ = [
    "INPUTS",
    "WAYPOINTS",
    "SHAPES",
    "VIA_INPUTS",
    "via_columns",
    "DomainError",
    "InfeasibleError",
    "T_MIN",
    "T_MAX",
    "Q_MAX",
    "MOVE_MIN",
    "POLE_MARGIN",
    "pole_bound",
    "pole_margin",
    "check_time_unit",
    "model_times",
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


#: Times ``t_v, t_s`` (seconds): derivatives scale like ``1/T**3`` and a recording resolves 1 ns
#: (201 samples of ``T_MIN`` are 5 ns apart); a recording holds ``|t| <= 9.2e9`` s, and limits
#: or designs stretch times by up to 32 (``docs/model.md``, "Numerical domain").
T_MIN, T_MAX = 1e-6, 1e6
#: Largest ``|q0|, |via|, |final|``.
Q_MAX = 1e12
#: A waypoint move (``via - q0``, ``final - via``; ``final - q0`` point to point) is 0 or at least
#: this times ``max(|q0|, |via|, |final|)``: float64 places every position to ~1e-15 of that, so a
#: shorter move is lost in rounding (``q0 = 1e20, via = 180, final = 120`` gave q(t_s) = 0).
MOVE_MIN = 1e-6
#: Shapes stay at least ``POLE_MARGIN * max(1, T)`` below the pole bound (the rounding of
#: ``g_T`` must not reach the pole).
POLE_MARGIN = 1e-9
#: A solution passes its waypoints to ``PASS_TOL * max(|q0|, |via|, |final|)`` (measured:
#: <= 7e-13 inside the numerical domain away from r = 1; ``docs/model.md``, "Numerical domain").
PASS_TOL = 1e-10
#: ``|1 - r|`` at or below this counts as ``r = 1``: rounding noise, a zero diagonal of the
#: closed form's system.
SINGULAR_RATE = 8 * float(np.finfo(float).eps)
#: The error of a rounded ``r`` (measured <= 2.2 eps), relative to ``|S_v - S_f|``: a via point's
#: miss that an evaluation sharing ``r`` cannot see.
RATE_ROUNDING = 4 * float(np.finfo(float).eps)


def pole_bound(T):
    """Smallest value of ``g_T(t) = t + T/t - 1`` on ``(0, T]``: the shape parameter must stay below.

    ``2 sqrt(T) - 1`` for ``T >= 1`` (minimum at ``t = sqrt(T)``), ``T`` for ``T < 1``
    (minimum at ``t = T``).  Works on scalars and arrays.
    """
    T = np.asarray(T, dtype=float)
    with np.errstate(invalid="ignore"):
        out = np.where(T >= 1.0, 2.0 * np.sqrt(np.maximum(T, 0.0)) - 1.0, T)
    return out[()] if out.ndim == 0 else out


def pole_margin(T):
    """Least distance of a shape below :func:`pole_bound`: ``POLE_MARGIN * max(1, T)``."""
    return POLE_MARGIN * np.maximum(1.0, np.asarray(T, dtype=float))


def _shape_ok(b, T):
    return b <= pole_bound(T) - pole_margin(T)


def _times_ok(T):
    return (T >= T_MIN) & (T <= T_MAX)


def _move_ok(start, stop, W):
    d = np.abs(stop - start)
    return (d == 0) | (d >= MOVE_MIN * W)


_TIME_UNIT = "a finite number > 0 (seconds per model time unit; 1: the article's seconds)"


def check_time_unit(time_unit) -> float:
    """``time_unit`` as a float: seconds per model time unit, finite and > 0 (else DomainError)."""
    if isinstance(time_unit, bool) or not isinstance(time_unit, int | float | np.integer | np.floating) \
            or not (math.isfinite(time_unit) and time_unit > 0):
        raise DomainError("time_unit", time_unit, _TIME_UNIT)
    return float(time_unit)


def model_times(p: dict) -> dict:
    """Arrays of cases with their times in the model's unit: ``t_v / u``, ``t_s / u`` for
    ``u = p["time_unit"]`` (``(N,)``); ``p`` itself when it has no ``time_unit``."""
    if "time_unit" not in p:
        return p
    u = np.asarray(p["time_unit"], float)
    out = dict(p)
    out["t_s"] = np.asarray(p["t_s"], float) / u
    t_v = np.asarray(p["t_v"], float)
    out["t_v"] = t_v / (u.reshape(-1, 1) if t_v.ndim == 2 and u.ndim else u)
    return out


def via_columns(p: dict) -> dict:
    """The via inputs of arrays of cases as ``(N, k)`` (``(N,)`` is one via point)."""
    return {k: p[k] if p[k].ndim == 2 else p[k][:, None] for k in VIA_INPUTS}


def in_domain(p: dict) -> np.ndarray:
    """Vectorized domain test of arrays of cases (a dict of :data:`INPUTS`, shape ``(N,)``; the
    via inputs ``(N, k)`` for ``k`` via points, docs/model.md "13. Several via points").

    ``via = NaN`` marks a point-to-point case, whose via inputs are not checked.  True where the
    case is finite on ``[0, t_s]``; :func:`domain_violations` says why a case is not.
    """
    scaled = "time_unit" in p
    p = {k: np.asarray(p[k], float) for k in (*INPUTS, "time_unit") if k in p}
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        m = model_times(p)  # the model's times: pole bounds there (p itself without a time_unit)
        w, wm = via_columns(p), via_columns(m)
        via = ~np.isnan(w["via"][:, 0])
        W = np.fmax(np.abs(p["q0"]), np.abs(p["final"]))
        end = (np.isfinite(np.stack([p[k] for k in ("q0", "final", "t_s", "n", "a")])).all(0)
               & _times_ok(p["t_s"]) & (p["n"] > 1) & _shape_ok(p["a"], m["t_s"]) & (W <= Q_MAX))
        later = np.concatenate([w["t_v"][:, 1:], p["t_s"][:, None]], axis=1)  # the next time
        term = (np.isfinite(np.stack([w[k] for k in VIA_INPUTS])).all(0)
                & _times_ok(w["t_v"]) & (w["t_v"] < later) & (w["n_v"] > 1)
                & _shape_ok(w["a_v"], wm["t_v"]) & (np.abs(w["via"]) <= Q_MAX))
        if scaled:
            u = p["time_unit"]
            end &= np.isfinite(u) & (u > 0) & _times_ok(m["t_s"])
            later_m = np.concatenate([wm["t_v"][:, 1:], m["t_s"][:, None]], axis=1)
            term &= _times_ok(wm["t_v"]) & (wm["t_v"] < later_m)
        term = term.all(1)
        W = np.fmax(W, np.abs(w["via"]).max(1))
        path = np.concatenate([p["q0"][:, None], w["via"], p["final"][:, None]], axis=1)
        moves = np.where(via, _move_ok(path[:, :-1], path[:, 1:], W[:, None]).all(1),
                         _move_ok(p["q0"], p["final"], W))
    return end & moves & (term | ~via)


def check_batch(p: dict) -> None:
    """Raise the first bad case's first :class:`DomainError` (arrays of cases, as :func:`in_domain`)."""
    bad = np.flatnonzero(~in_domain(p))
    if not bad.size:
        return
    k = bad[0]
    row = {key: np.asarray(p[key], float)[k] for key in (*INPUTS, "time_unit") if key in p}
    row = {key: (float(v) if v.ndim == 0 else [float(x) for x in v]) for key, v in row.items()}
    if np.isnan(np.atleast_1d(row["via"])[0]):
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
    q0, final, t_s, n, a, via=None, t_v=None, n_v=None, a_v=None, time_unit=1.0
) -> list[DomainError]:
    """Every domain violation of one parameter set, in a stable order (no exception raised).

    ``via is None`` means a point-to-point trajectory; then ``t_v``, ``n_v`` and ``a_v`` are
    ignored.  Sequences for ``via, t_v`` (and ``n_v, a_v``, or one number for all) are ``k`` via
    points (errors name the 0-based index: ``t_v[1]`` is the second).  ``time_unit`` ``u``: the
    pole bounds at the model times ``T / u``, which must also lie in ``[T_MIN, T_MAX]`` (errors
    name ``t_v / time_unit``).  Used by :func:`check_via`/:func:`check_point_to_point` and by
    study validation, which reports all problems at once.
    """
    errors: list[DomainError] = []
    try:
        u = check_time_unit(time_unit)
    except DomainError as err:
        errors.append(err)
        u = None

    def finite(name, value):
        try:
            return _finite(name, value)
        except DomainError as err:
            errors.append(err)
            return None

    def position(name, value):
        v = finite(name, value)
        if v is not None and abs(v) > Q_MAX:
            errors.append(DomainError(name, v, f"|{name}| <= {Q_MAX:g} (numerical domain)"))
            return None
        return v

    def shape(name, b, T_name, T):
        if b is None or T is None or u is None:
            return
        if u != 1.0:  # the pole bound of the model's time
            T, T_name = T / u, f"{T_name} / time_unit"
        bound = float(pole_bound(T))
        if not b < bound:
            errors.append(DomainError(name, b, f"{name} < {bound:.6g} (the pole bound for "
                                               f"{T_name} = {T:g})"))
        elif not _shape_ok(b, T):
            errors.append(DomainError(name, b, f"{name} <= {bound:.10g} - {float(pole_margin(T)):.3g} "
                                               f"(the pole bound for {T_name} = {T:g}, less the "
                                               f"rounding margin {POLE_MARGIN:g} x max(1, {T_name}))"))

    def time(name, T):
        if T is not None and not T_MIN <= T <= T_MAX:
            errors.append(DomainError(name, T, f"{T_MIN:g} <= {name} <= {T_MAX:g} s (numerical domain)"))
            return None
        if T is not None and u is not None and u != 1.0 and not T_MIN <= T / u <= T_MAX:
            errors.append(DomainError(name, T, f"{T_MIN:g} <= {name} / time_unit <= {T_MAX:g} "
                                               f"(numerical domain; it is {T / u:g} for time_unit "
                                               f"= {u:g})"))
            return None
        return T

    q0 = position("q0", q0)
    final = position("final", final)
    t_s = finite("t_s", t_s)
    n = finite("n", n)
    a = finite("a", a)
    if t_s is not None and t_s <= 0:
        errors.append(DomainError("t_s", t_s, "t_s > 0"))
        t_s = None
    t_s = time("t_s", t_s)
    if n is not None and n <= 1:
        errors.append(DomainError("n", n, "n > 1"))
    shape("a", a, "t_s", t_s)
    if via is None:
        _moves(errors, [("final", "q0", q0, final)], [q0, final])
        return errors
    if np.ndim(via) == 0:
        via = position("via", via)
        t_v = finite("t_v", t_v)
        n_v = finite("n_v", n_v)
        a_v = finite("a_v", a_v)
        if t_v is not None:
            if t_v <= 0 or (t_s is not None and t_v >= t_s):
                bound = f"{t_s:g}" if t_s is not None else "t_s"
                errors.append(DomainError("t_v", t_v, f"0 < t_v < t_s = {bound}"))
                t_v = None
        t_v = time("t_v", t_v)
        if n_v is not None and n_v <= 1:
            errors.append(DomainError("n_v", n_v, "n_v > 1"))
        shape("a_v", a_v, "t_v", t_v)
        _moves(errors, [("via", "q0", q0, via), ("final", "via", via, final)], [q0, via, final])
        return errors
    return _via_points(errors, position, finite, time, shape, q0, final, t_s, via, t_v, n_v, a_v)


def _via_points(errors, position, finite, time, shape, q0, final, t_s, via, t_v, n_v, a_v):
    """:func:`domain_violations` of ``k`` via points (sequences; ``n_v``, ``a_v`` may be one
    number for all): each value named with its index (``t_v[1]``), the times sorted in
    ``(0, t_s)``, every term below its pole bound, every move resolvable."""
    k = len(via)
    values = {}
    for name, seq in (("via", via), ("t_v", t_v), ("n_v", n_v), ("a_v", a_v)):
        if name in ("n_v", "a_v") and np.ndim(seq) == 0:
            seq = [seq] * k
        if np.ndim(seq) != 1 or len(seq) != k or k == 0:
            errors.append(DomainError(name, seq, f"a sequence of k = {k} values, one per via point "
                                                 f"(via has {k}; k >= 1)" if k else
                                      "a sequence of k >= 1 values, one per via point"))
            return errors
        values[name] = seq
    via = [position(f"via[{j}]", x) for j, x in enumerate(values["via"])]
    t_v = [finite(f"t_v[{j}]", x) for j, x in enumerate(values["t_v"])]
    n_v = [finite(f"n_v[{j}]", x) for j, x in enumerate(values["n_v"])]
    a_v = [finite(f"a_v[{j}]", x) for j, x in enumerate(values["a_v"])]
    for j in range(k):
        name, T = f"t_v[{j}]", t_v[j]
        if T is None:
            continue
        before = t_v[j - 1] if j else 0.0  # the earlier time (None if it is itself bad)
        if T <= 0 or (before is not None and T <= before) or (t_s is not None and T >= t_s):
            lo = "0" if not j else f"t_v[{j - 1}] = {before:g}" if before is not None else f"t_v[{j - 1}]"
            hi = "t_s" + (f" = {t_s:g}" if t_s is not None else "")
            errors.append(DomainError(name, T, f"{lo} < {name} < {hi} (via times increasing, before t_s)"))
            t_v[j] = None
        t_v[j] = time(name, t_v[j])
        if n_v[j] is not None and n_v[j] <= 1:
            errors.append(DomainError(f"n_v[{j}]", n_v[j], f"n_v[{j}] > 1"))
        shape(f"a_v[{j}]", a_v[j], name, t_v[j])
    path = [("q0", q0), *((f"via[{j}]", x) for j, x in enumerate(via)), ("final", final)]
    moves = [(path[j + 1][0], path[j][0], path[j][1], path[j + 1][1]) for j in range(k + 1)]
    _moves(errors, moves, [x for _, x in path])
    return errors


def _moves(errors: list, moves, positions) -> None:
    """Append a :class:`DomainError` per move below ``MOVE_MIN`` times the largest position."""
    if any(x is None for x in positions):
        return
    W = max(abs(x) for x in positions)
    for name, other, start, stop in moves:
        d = abs(stop - start)
        if d and d < MOVE_MIN * W:
            errors.append(DomainError(
                name, stop, f"|{name} - {other}| = 0 or >= {MOVE_MIN:g} x max |position| = "
                            f"{MOVE_MIN * W:.3g} (it is {d:.3g}: lost in float64 rounding at "
                            f"{W:.3g})"))


def check_point_to_point(q0, final, t_s, n, a, time_unit=1.0) -> None:
    """Raise the first :class:`DomainError` of a point-to-point parameter set."""
    errors = domain_violations(q0, final, t_s, n, a, time_unit=time_unit)
    if errors:
        raise errors[0]


def check_via(q0, via, final, t_v, t_s, n, a, n_v, a_v, time_unit=1.0) -> None:
    """Raise the first :class:`DomainError` of a via-point parameter set."""
    errors = domain_violations(q0, final, t_s, n, a, via=via, t_v=t_v, n_v=n_v, a_v=a_v,
                               time_unit=time_unit)
    if errors:
        raise errors[0]
