"""Tests: automatic shape design (pipeline/design)."""
