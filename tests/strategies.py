"""Hypothesis strategies drawing valid (and invalid) IOSTV-HF parameter sets."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from pipeline.domain import pole_bound

positions = st.floats(-360.0, 360.0, allow_nan=False)
bases = st.floats(math.log(1.05), math.log(300.0)).map(math.exp)  # log-uniform n > 1
margins = st.floats(0.05, 8.0)  # distance below the pole bound


@st.composite
def via_cases(draw, t_s=st.floats(0.2, 20.0)):
    """A valid via-point parameter set (a dict of solve()'s keyword arguments)."""
    ts = draw(t_s)
    tv = ts * draw(st.floats(0.05, 0.95))
    return dict(
        q0=draw(positions), via=draw(positions), final=draw(positions), t_v=tv, t_s=ts,
        n=draw(bases), a=float(pole_bound(ts)) - draw(margins),
        n_v=draw(bases), a_v=float(pole_bound(tv)) - draw(margins),
    )


@st.composite
def point_cases(draw):
    """A valid point-to-point parameter set."""
    ts = draw(st.floats(0.2, 20.0))
    return dict(q0=draw(positions), final=draw(positions), t_s=ts, n=draw(bases),
                a=float(pole_bound(ts)) - draw(margins))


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
