"""Tests: the report (pipeline/report)."""
