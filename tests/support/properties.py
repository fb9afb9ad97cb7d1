"""The example count of a property test that is slow per example, under the CI profile.

The CI profile (``HYPOTHESIS_PROFILE=ci``, tests/conftest.py) runs 500 examples a
property. A few properties simulate seconds of the 500 Hz controller for each example
(0.1-0.2 s an example on this 2-core machine): at 500 examples each took 70-100 s, most
of the parallel pass. :func:`slow_property` runs those at :data:`CI_SLOW_EXAMPLES` under
the CI profile, twice the dev profile's 100 (what a developer's run gives each), and
leaves every other profile's count as it is: the nightly profile still runs 10,000,
the mutation profile 25, the dev profile 100.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

from hypothesis import settings

#: examples a slow property runs under the CI profile
CI_SLOW_EXAMPLES = 200

T = TypeVar("T", bound=Callable[..., object])


def slow_property_settings(**extra: object) -> settings:
    """The settings of a slow property: the loaded profile's, with ``extra``, and at most
    :data:`CI_SLOW_EXAMPLES` examples when that profile is ``ci``."""
    if os.environ.get("HYPOTHESIS_PROFILE") == "ci":
        extra.setdefault("max_examples", min(settings().max_examples, CI_SLOW_EXAMPLES))
    return settings(**extra)  # type: ignore[arg-type]


def slow_property(test: T) -> T:
    """Decorator (above ``@given``) for a property that is slow per example."""
    return slow_property_settings()(test)


__all__ = ["CI_SLOW_EXAMPLES", "slow_property", "slow_property_settings"]
