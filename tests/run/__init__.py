"""Tests: running studies (pipeline/run): runner, executors, faults."""
