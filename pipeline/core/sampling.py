"""A trajectory sampled at a control rate: the sample times, the samples as a table and as the
ROS ``trajectory_msgs/JointTrajectory`` layout.

A controller reads one sample every ``1 / rate`` seconds and holds it until the next one, so
the times are ``k / rate`` (each correctly rounded, not accumulated) from 0 up to the duration,
and the duration itself last: the motion ends on its final waypoint even when the duration is
not a multiple of the period.  A sample at a via time is the right limit there (what holds from
that time on).  ``time_from_start`` counts nanoseconds, so the period is at least 1 µs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from ..errors import UsageError

__all__ = ["ORDERS", "MAX_RATE", "MAX_SAMPLES", "check_rate", "rate_times", "sample_frame",
           "joint_trajectory", "duration_msg", "sampled"]

#: The sampled derivatives, in order: position, velocity, acceleration, jerk.
ORDERS = ("q", "v", "a", "j")
#: The highest rate (Hz): a period of 1 µs keeps ``time_from_start`` (nanoseconds) increasing.
MAX_RATE = 1e6
#: The most samples of one trajectory (8 bytes x 4 derivatives x joints each).
MAX_SAMPLES = 10_000_000
#: Positions in degrees are radians in a JointTrajectory (ROS's units, REP 103).
_TO_SI = {"deg": math.pi / 180.0, "rad": 1.0, "m": 1.0}


def check_rate(rate, name: str = "rate") -> float:
    """``rate`` as a float; UsageError unless a finite number in (0, :data:`MAX_RATE`] Hz
    (``name``: the argument's, ``--rate`` for the command's option)."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(rate, bool) or not (0.0 < value <= MAX_RATE):  # NaN fails the comparison
        given = f"{name} {rate}" if name.startswith("--") else f"{name} = {rate!r}"  # an option
        raise UsageError(f"{given}: samples a second, a finite number > 0 and at most "
                         f"{MAX_RATE:.0e} Hz")
    return value


def rate_times(duration: float, rate: float) -> np.ndarray:
    """``k / rate`` for ``k = 0, 1, ...`` below ``duration`` and ``duration`` last: strictly
    increasing, at least 1 ns apart (a grid time within 1 ns of the end is the end)."""
    rate = check_rate(rate)
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise UsageError(f"duration = {duration!r}: a finite number of seconds > 0 is required")
    n = math.floor(duration * rate) + 1
    if n > MAX_SAMPLES:
        raise UsageError(f"rate = {rate:g}: {n} samples of {duration:g} s, more than "
                         f"{MAX_SAMPLES} (a lower rate)")
    t = np.arange(n + 1) / rate
    t = t[t < duration - 1e-9]
    return np.append(t, duration)


def sample_frame(t: np.ndarray, P: np.ndarray, names: Sequence[str] | None = None,
                 attrs: dict | None = None) -> pd.DataFrame:
    """Samples ``P`` (4, m) of one joint, or (4, dof, m), at times ``t`` (m,) as a table.

    One joint: columns ``t, q, v, a, j``; several (``names``, one per joint): ``t``, then
    ``q_<name>`` for every joint, then ``v_..``, ``a_..``, ``j_..`` (the JointTrajectory's
    grouping).  ``attrs`` (units, joint names, provenance) become ``DataFrame.attrs``.
    """
    P = np.asarray(P, float)
    t = np.asarray(t, float)
    if P.ndim == 2:
        cols = {"t": t, **{o: P[i] for i, o in enumerate(ORDERS)}}
    else:
        names = list(names) if names is not None else [f"joint{j}" for j in range(P.shape[1])]
        if len(names) != P.shape[1]:
            raise ValueError(f"names: {len(names)} for {P.shape[1]} joints")
        cols = {"t": t, **{f"{o}_{n}": P[i, j] for i, o in enumerate(ORDERS)
                           for j, n in enumerate(names)}}
    df = pd.DataFrame(cols)
    df.attrs.update(attrs or {})
    return df


def duration_msg(t: float) -> dict:
    """A time in seconds as ``builtin_interfaces/Duration``: ``{"sec": int, "nanosec": int}``,
    ``0 <= nanosec < 1e9`` (rounded to the nearest nanosecond)."""
    ns = int(round(float(t) * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory(t: np.ndarray, P: np.ndarray, names: Sequence[str], units: str = "rad",
                     frame_id: str = "") -> dict:
    """Samples ``P`` (4, dof, m) at times ``t`` (m,) as a ``trajectory_msgs/JointTrajectory``
    (ROS 2's field names): ``header {stamp {sec, nanosec}, frame_id}``, ``joint_names`` and
    ``points``, each ``positions, velocities, accelerations`` (floats, one per joint),
    ``effort`` (empty) and ``time_from_start {sec, nanosec}``.  Positions in ``units`` are
    given in ROS's SI units (degrees as radians); the jerk has no field."""
    scale = _TO_SI.get(units)
    if scale is None:
        raise ValueError(f"units = {units!r}: one of {', '.join(_TO_SI)}")
    P = np.asarray(P, float) * scale
    rows = [P[i].T.tolist() for i in range(3)]  # (m, dof) lists: one pass, not per cell
    points = [{"positions": q, "velocities": v, "accelerations": a, "effort": [],
               "time_from_start": duration_msg(tk)}
              for q, v, a, tk in zip(*rows, np.asarray(t, float).tolist(), strict=True)]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": str(frame_id)},
            "joint_names": [str(n) for n in names], "points": points}


def sampled(duration: float, rate: float, f: Callable[[np.ndarray], np.ndarray]):
    """``t`` (:func:`rate_times`) and ``f(t)``, the profiles (4, ...) there."""
    t = rate_times(duration, rate)
    return t, np.asarray(f(t), float)
