"""Hypothesis profiles: how many examples a property runs, by where it runs.

``dev`` (the default) 100 examples a property, ``ci`` 500, ``nightly`` 10,000, and
``mutation`` 25 (reproducible, no shrinking), chosen by ``HYPOTHESIS_PROFILE``.

A property whose single example costs tens of milliseconds of CPU (a closed-loop run
of the controller for seconds of simulated time, a CiA 402 link built from its EDS)
takes :func:`costly`: in CI it runs :data:`COSTLY_CI_EXAMPLES`, Hypothesis's own
default count, and in every other profile the profile's count (10,000 nightly). At
500, those eight properties took 230 s of the parallel pass's 537 s of CPU
(docs/development.md, "The tests").
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, Phase, settings

#: the profile this session runs (conftest.py loads it)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "dev")
#: the profiles :func:`register_and_load` registers
PROFILES = ("dev", "ci", "nightly", "mutation")
#: the examples a costly property runs in the ``ci`` profile
COSTLY_CI_EXAMPLES = 100


def register_and_load() -> None:
    """Register the four profiles and load :data:`PROFILE`; an unknown name ends the
    session in one line naming it and the known ones (exit status 2)."""
    quiet = [HealthCheck.too_slow]
    settings.register_profile("ci", max_examples=500, deadline=None,
                              suppress_health_check=quiet)
    settings.register_profile("nightly", max_examples=10_000, deadline=None,
                              suppress_health_check=quiet)
    # scripts/mutation: few, reproducible examples per mutant, and no shrinking (a mutant
    # is killed by the first failing example; shrinking only costs time)
    settings.register_profile("mutation", max_examples=25, deadline=None, derandomize=True,
                              database=None, phases=(Phase.explicit, Phase.generate),
                              report_multiple_bugs=False, suppress_health_check=quiet)
    settings.register_profile("dev", max_examples=100, deadline=None,
                              suppress_health_check=quiet)
    if PROFILE not in PROFILES:
        pytest.exit(f"HYPOTHESIS_PROFILE={PROFILE!r}: expected one of "
                    f"{', '.join(PROFILES)}", returncode=2)
    settings.load_profile(PROFILE)


def costly() -> settings:
    """The settings of a property whose one example costs tens of milliseconds: the
    loaded profile's, with :data:`COSTLY_CI_EXAMPLES` examples in ``ci``."""
    if PROFILE == "ci":
        return settings(settings.default, max_examples=COSTLY_CI_EXAMPLES)
    return settings(settings.default)
