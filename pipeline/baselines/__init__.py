"""Baselines the homotopy is compared with: Williams' polynomial, the exact 1-DOF optimum,
toppra's retiming, ruckig's jerk-limited motion.

:mod:`~pipeline.baselines.registry` lists them (a :class:`Method` per baseline: how it runs on a
:class:`BaselineCase`, giving a :class:`BaselineResult`); one module per algorithm:
:mod:`~pipeline.baselines.williams`, :mod:`~pipeline.baselines.optimum`,
:mod:`~pipeline.baselines.toppra_path` (1-DOF toppra, on :mod:`~pipeline.baselines.toppra_setup`
and :mod:`~pipeline.baselines.toppra_motion`), :mod:`~pipeline.baselines.toppra_joints`
(multi-DOF toppra) and :mod:`~pipeline.baselines.jerk` (ruckig); at fixed times
:mod:`~pipeline.baselines.least_peak` (the certified least peak |v|, |a|, |j| through waypoints
at given times) and :mod:`~pipeline.baselines.min_jerk` (the minimum-jerk spline), run as
baselines by :mod:`~pipeline.baselines.fixed_time`.
"""

import importlib

from .case import NO_TRAJECTORY, BaselineCase, baseline_cases
from .jerk import (
    VARIANTS,
    JerkResult,
    ruckig_best_via,
    ruckig_free_via,
    ruckig_through_via,
    ruckig_through_waypoints,
)
from .min_jerk import min_jerk_spline
from .optimum import path_optimal_duration
from .registry import BASELINES, HOMOTOPY, METHODS, Method
from .result import BaselineResult
from .williams import (
    EQ27,
    polynomial_profile,
    williams_coefficients,
    williams_shortest_duration,
    williams_through,
)

#: Imported on first use: toppra's modules import scipy (~0.6 s), and this package is imported for
#: the registry's names and colours alone.
_TOPPRA = {name: ".toppra_path" for name in ("RetimeResult", "retime_path", "retime_waypoints")} | {
    name: ".toppra_joints" for name in ("JointRetimeResult", "joint_lower_bound", "retime_joint_path")}

__all__ = [
    "BASELINES", "HOMOTOPY", "METHODS", "Method", "BaselineCase", "BaselineResult", "baseline_cases",
    "NO_TRAJECTORY",
    "EQ27", "polynomial_profile", "williams_coefficients", "williams_shortest_duration",
    "path_optimal_duration", "RetimeResult", "retime_path", "retime_waypoints", "JointRetimeResult",
    "retime_joint_path", "joint_lower_bound", "JerkResult", "ruckig_through_via", "ruckig_best_via",
    "ruckig_free_via", "VARIANTS", "williams_through", "ruckig_through_waypoints",
    "min_jerk_spline",  # (least_peak's function stays in its module: the names would clash)
]


def __getattr__(name: str):
    if name in _TOPPRA:
        return getattr(importlib.import_module(_TOPPRA[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
