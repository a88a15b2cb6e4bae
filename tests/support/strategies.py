"""Hypothesis strategies drawing valid (and invalid) IOSTV-HF parameter sets."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from pipeline.core.domain import MOVE_MIN, POLE_MARGIN, Q_MAX, T_MAX, T_MIN, pole_bound

positions = st.floats(-360.0, 360.0, allow_nan=False)
bases = st.floats(math.log(1.05), math.log(300.0)).map(math.exp)  # log-uniform n > 1
margins = st.floats(0.05, 8.0)  # distance below the pole bound


def resolvable(*w: float) -> tuple[float, ...]:
    """Waypoints with every move below ``MOVE_MIN`` x the largest one made 0 (numerical domain)."""
    top = max(abs(x) for x in w)
    out = [w[0]]
    for x in w[1:]:
        out.append(out[-1] if 0 < abs(x - out[-1]) < MOVE_MIN * top else x)
    return tuple(out)


@st.composite
def via_cases(draw, t_s=st.floats(0.2, 20.0)):
    """A valid via-point parameter set (a dict of solve()'s keyword arguments)."""
    ts = draw(t_s)
    tv = ts * draw(st.floats(0.05, 0.95))
    q0, via, final = resolvable(draw(positions), draw(positions), draw(positions))
    return dict(
        q0=q0, via=via, final=final, t_v=tv, t_s=ts,
        n=draw(bases), a=float(pole_bound(ts)) - draw(margins),
        n_v=draw(bases), a_v=float(pole_bound(tv)) - draw(margins),
    )


@st.composite
def point_cases(draw):
    """A valid point-to-point parameter set."""
    ts = draw(st.floats(0.2, 20.0))
    q0, final = resolvable(draw(positions), draw(positions))
    return dict(q0=q0, final=final, t_s=ts, n=draw(bases), a=float(pole_bound(ts)) - draw(margins))


def _log_uniform(lo: float, hi: float):
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


# The strategies the composites below draw from, made once: a strategy made inside a draw is
# validated again at every draw (half the time of drawing 10,000 cases).
_DURATIONS = _log_uniform(T_MIN, T_MAX)
_FRACTIONS = _log_uniform(1e-12, 0.5)
_SCALES = _log_uniform(1e-300, Q_MAX)
_MOVES = _log_uniform(MOVE_MIN, 1.0)
_SIGNS = st.sampled_from([-1.0, 1.0])
_TENTHS = st.integers(0, 9)
_GAPS = st.one_of(_log_uniform(1.01 * POLE_MARGIN, 1.0), _log_uniform(1.0, 1e6))
_BASE_EXCESS = _log_uniform(1e-12, 1e300)
_NEAR_ONE = _log_uniform(1e-12, 1e-3)


@st.composite
def domain_cases(draw):
    """A via-point case anywhere in the documented numerical domain, corners included
    (``docs/model.md``, "Numerical domain"): times in [T_MIN, T_MAX] with t_v / t_s from 1e-12
    to 1 - 1e-12, positions up to Q_MAX (moves 0 or >= MOVE_MIN x the largest), bases from
    1 + 1e-12 to 1e300, shapes from POLE_MARGIN to 1e6 (x max(1, T)) below the pole bound."""
    ts = draw(_DURATIONS)
    x = draw(_FRACTIONS)
    tv = max(T_MIN, ts * (x if draw(st.booleans()) else 1.0 - x))
    if not tv < ts:
        tv = ts / 2
    top = draw(_SCALES)

    def position():
        scale = 1.0 if draw(st.booleans()) else draw(_MOVES)
        return draw(_SIGNS) * top * scale

    q0 = position()
    via = q0 if draw(_TENTHS) == 0 else position()
    final = via if draw(_TENTHS) == 0 else position()
    q0, via, final = resolvable(q0, via, final)

    def shape(T):
        return float(pole_bound(T)) - draw(_GAPS) * max(1.0, T)

    return dict(q0=q0, via=via, final=final, t_v=tv, t_s=ts, n=1.0 + draw(_BASE_EXCESS),
                a=shape(ts), n_v=1.0 + draw(_BASE_EXCESS), a_v=shape(tv))


@st.composite
def near_r_one_cases(draw):
    """A case of :func:`domain_cases` at its ill-conditioned edge: ``t_v`` within ``1e-12`` to
    ``1e-3`` of ``t_s`` (relative), so ``r = P(t_v; t_s)`` is near 1 and ``|S_v - S_f|`` large,
    with the end term's base anywhere from ``1 + 1e-12`` to ``1e300`` (a large ``ln n`` amplifies
    the rounding of ``r``: issue 23's misses of up to 19x the tolerance)."""
    c = draw(domain_cases())
    tv = c["t_s"] * (1.0 - draw(_NEAR_ONE))
    if not T_MIN <= tv < c["t_s"]:
        return c
    a_v = min(c["a_v"], float(pole_bound(tv)) - 1.01 * POLE_MARGIN * max(1.0, tv))
    return {**c, "t_v": tv, "a_v": a_v}


BAD_VALUES = {
    "q0": [math.nan, math.inf],
    "via": [math.nan, -math.inf],
    "final": [math.nan, math.inf],
    "t_s": [0.0, -1.0, math.nan],
    "n": [1.0, 0.5, -2.0, math.nan, math.inf],
    "n_v": [1.0, 0.99, math.nan],
}


@st.composite
def invalid_via_cases(draw):
    """A via-point parameter set with exactly one invalid parameter: ``(case, name)``."""
    case = draw(via_cases())
    name = draw(st.sampled_from(["q0", "via", "final", "t_s", "t_v", "n", "a", "n_v", "a_v"]))
    if name == "t_v":
        value = draw(st.sampled_from([0.0, -0.5, case["t_s"], case["t_s"] * 1.5, math.nan]))
    elif name == "a":
        value = float(pole_bound(case["t_s"])) + draw(st.floats(0.0, 5.0))
    elif name == "a_v":
        value = float(pole_bound(case["t_v"])) + draw(st.floats(0.0, 5.0))
    elif name == "t_s":
        # t_s <= 0 (t_v then fails too, but t_s is reported first)
        value = draw(st.sampled_from(BAD_VALUES["t_s"]))
    else:
        value = draw(st.sampled_from(BAD_VALUES[name]))
    case[name] = value
    return case, name


def zero_slope_base_bound(T: float) -> float:
    """Largest base m for which the zero-slope rule ``b = T - log_m T`` stays below the pole
    bound (T > 1): ``(sqrt(T) - 1)**2 < ln T / ln m``, i.e. ``m < T**(1/(sqrt(T) - 1)**2)``."""
    return math.exp(math.log(T) / (math.sqrt(T) - 1.0) ** 2)


@st.composite
def zero_slope_bases(draw, T: float, cap: float = 300.0):
    """A base m > 1 for which the zero-slope (C1 / rest) rule is valid at duration T > 1."""
    top = min(cap, zero_slope_base_bound(T))
    return 1.0 + (top - 1.0) * draw(st.floats(0.02, 0.98))
