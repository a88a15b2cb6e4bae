"""Tests: the baselines (pipeline/baselines)."""
