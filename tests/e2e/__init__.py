"""Tests: end to end: the CLI as a user runs it, packaging, the README."""
