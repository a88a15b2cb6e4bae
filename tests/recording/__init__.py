"""Tests: Rerun recordings (pipeline/recording)."""
