"""Baselines the homotopy is compared with: Williams' polynomial, the exact 1-DOF optimum,
toppra's retiming, ruckig's jerk-limited motion.  :mod:`pipeline.baselines.registry` lists them."""

from .registry import BASELINES, HOMOTOPY, METHODS, Method

__all__ = ["BASELINES", "HOMOTOPY", "METHODS", "Method"]
