"""Tests: robots, dynamics, the tracking simulation (pipeline/robot)."""
