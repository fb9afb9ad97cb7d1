"""The always-on checks as streaming rules: :mod:`~hil.checks.rules.base` (the
:class:`~hil.checks.rules.base.Rule` base and what rules share),
:mod:`~hil.checks.rules.motion` (speed, acceleration, the backward gate),
:mod:`~hil.checks.rules.safety` (start interlock, stops, watchdog reaction and cause)
and :mod:`~hil.checks.rules.link` (one command per drive per tick, jitter).
:mod:`hil.checks.always_on` runs them."""
