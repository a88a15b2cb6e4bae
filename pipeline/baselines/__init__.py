"""Baselines: Williams polynomial, exact 1-DOF optimum, toppra retiming, ruckig jerk-limited."""
