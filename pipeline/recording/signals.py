"""A robot joint's signals for a recording: torques, their limits, tracking errors, thinned.

A motion's torques come at the samples of its dynamics (1001 for the homotopy and Williams, 9 a
toppra grid segment: ~9000), its tracking errors at the 1 kHz simulation steps; a recording
keeps about as many samples as the study's profiles (``[sampling] samples``): every sample index
of a uniform pick in index (:func:`thin`), and the other side of a discontinuity picked on one
side (two samples at one time: a torque jump stays a vertical step).  The values are the
dynamics' own at those samples, not interpolated.
"""

from __future__ import annotations

import numpy as np

from .arm import ARM
from .entities import LIMIT_METHODS

__all__ = ["thin", "joint_signals", "joint_profiles", "joint_series_text", "PROFILE"]

PROFILE = "profile"
"""The key of a joint's series that holds its profiles of the multi-joint motions (toppra's
retiming): recorded with its profiles, not as a signal."""


def joint_series_text(series: object, joint_name: str, problem_id: str) -> str:
    """A robot joint's series text: its joint name, after its motion's series text when that
    says more than the motion's id (a study of several motions): ``panda_joint1``,
    ``t_v=1.5 panda_joint1``."""
    text = " ".join(str(series or "").split())
    if not text or text == str(problem_id)[:len(text)]:
        return str(joint_name)
    return f"{text} {joint_name}"


def thin(t: np.ndarray, samples: int) -> np.ndarray:
    """Indices of about ``samples`` of the non-decreasing times ``t``, ends included: a uniform
    pick in index, plus the partner of every picked sample that shares its time."""
    m = t.size
    if m <= samples:
        return np.arange(m)
    pick = np.unique(np.rint(np.linspace(0, m - 1, max(2, samples))).astype(np.int64))
    same = np.flatnonzero(np.diff(t) == 0)  # t[i] == t[i + 1]: both sides of a jump
    left = same[np.isin(same + 1, pick)]
    right = same[np.isin(same, pick)] + 1
    return np.union1d(pick, np.concatenate([left, right]))


def joint_signals(series: dict, tau_max: float, samples: int) -> dict:
    """The recorded signals of one joint: ``{quantity: {method: (t, y)}}``.

    ``series`` is the joint's full series (:data:`pipeline.design.rows.JOINT_SERIES`: quantity to
    method to ``(t, y)``); each is thinned to about ``samples`` (:func:`thin`).  The torques get
    the joint's limits ``tau_max`` and ``-tau_max`` as two-sample series over the longest
    trajectory (a constant line; left out when ``tau_max`` is not finite).
    """
    out: dict[str, dict] = {}
    for quantity, methods in series.items():
        if quantity in (PROFILE, ARM):
            continue
        thinned = {}
        for method, (t, y) in methods.items():
            t, y = np.asarray(t, float), np.asarray(y, float)
            k = thin(t, samples)
            thinned[method] = (t[k], y[k])
        if quantity == "torque" and thinned and np.isfinite(tau_max):
            ends = np.array([0.0, max(float(t[-1]) for t, _ in thinned.values())])
            for method, sign in zip(LIMIT_METHODS, (1.0, -1.0), strict=True):
                thinned[method] = (ends, np.full(2, sign * float(tau_max)))
        if thinned:
            out[quantity] = thinned
    return out


def joint_profiles(series: dict, samples: int) -> dict:
    """A joint's profiles of the multi-joint motions (``series[PROFILE]``: method to ``(t, P)``,
    ``P`` of shape (4, m)), each thinned to about ``samples`` (:func:`thin`)."""
    out = {}
    for method, (t, P) in series.get(PROFILE, {}).items():
        t = np.asarray(t, float)
        k = thin(t, samples)
        out[method] = (t[k], np.asarray(P, float)[:, k])
    return out
