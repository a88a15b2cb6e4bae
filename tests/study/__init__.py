"""Tests: study files (pipeline/study)."""
