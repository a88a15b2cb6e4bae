"""Helpers of the tests: hypothesis strategies, CLI runs, headless Chromium."""
