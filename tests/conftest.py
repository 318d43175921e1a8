"""Suite-wide test settings: Hypothesis runs derandomized, so every run is reproducible.

The ``"coopdiag"`` profile (loaded by default) seeds Hypothesis from each test's own hash
(``derandomize=True``) and keeps no example database, so a run draws the same examples on
every machine until the test or Hypothesis changes. Per-test ``@settings(max_examples=...,
deadline=None)`` still apply on top of it. For an exploratory, randomized run set
``COOPDIAG_HYPOTHESIS_PROFILE=explore`` (random seeds, the per-test example counts).
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("coopdiag", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("COOPDIAG_HYPOTHESIS_PROFILE", "coopdiag"))
