"""Tests: the numerical core (pipeline/core): model, solvers, metrics, kernels."""
