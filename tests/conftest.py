"""Hypothesis profiles: ``ci`` (derandomized: the same examples on every run and machine, so a
red CI is a real change, not a new draw) under CI, ``dev`` (twice the examples, random, with
the example database) elsewhere; ``HYPOTHESIS_PROFILE`` picks one.  A test's own ``@settings``
still wins over a profile (its example count stays what it states)."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("dev", max_examples=2 * settings.default.max_examples)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev"))
