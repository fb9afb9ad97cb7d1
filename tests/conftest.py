"""Shared pytest setup: hypothesis profiles (CI runs >= 500 examples per property,
nightly 10,000)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(  # a nightly job: HYPOTHESIS_PROFILE=nightly scripts/test ...
    "nightly", max_examples=10_000, deadline=None,
    suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(  # scripts/mutation: few, reproducible examples per mutant
    "mutation", max_examples=25, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "dev", max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
