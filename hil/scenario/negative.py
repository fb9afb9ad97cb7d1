"""Negative scenarios name what must fail, and the golden reference is not optional.

A negative scenario (one that proves a check bites) lists in
``expect_failures`` what must fail: its own expectations (by their ``name``, or
``expect:<name>``), always-on checks (:data:`ALWAYS_ON_CHECKS`, ``golden``
included), course checks, and fault causes (``cause:<kind>``, a
:class:`~firmware_bridge.faults.FaultKind` by its lower-case name, e.g.
``cause:can_send_failed``). It meets its verdict only when exactly those fail:
a run where golden drift alone, or another check, fails instead does not count.

A fault cause entry is met when the controller latched a fault of that kind in
the run (the typed causes of the run's fault events, ESTOP included). When the
scenario lists any cause, the latched causes are part of "exactly": a fault of
a kind it does not list makes it not meet its verdict, as does a listed kind
that never latched. A scenario that lists no cause says nothing about faults.
Causes only sharpen a negative scenario: at least one check must be named too
(a run whose checks all pass has verdict pass, never the expected fail).

A scenario without a golden reference file is an error (the ``golden`` check
fails) unless it says ``golden: none``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from firmware_bridge.faults import FaultKind

#: every always-on check's name (hil.checks.always_on, hil.checks.golden); a test pins this list to
#: the names the checks produce, so it cannot go stale
ALWAYS_ON_CHECKS: tuple[str, ...] = (
    "speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max",
    "accel.v", "accel.omega", "gate.v_ref", "gate.reverse_stop", "gate.standstill",
    "interlock.start",
    "stop.release", "stop.fault", "stop.distance", "cycle.frames", "cycle.jitter", "watchdog.reaction",
    "watchdog.cause", "golden",
)
#: the course checks of a scenario on a named course (hil.sim.course)
COURSE_CHECKS: tuple[str, ...] = ("course.gates", "course.markers", "course.lap_time")
EXPECT_PREFIX = "expect:"
CAUSE_PREFIX = "cause:"
#: the fault kinds a ``cause:<kind>`` entry may name (every FaultKind but NONE)
FAULT_CAUSES: tuple[str, ...] = tuple(k.name.lower() for k in FaultKind
                                      if k is not FaultKind.NONE)


def is_cause(name: str) -> bool:
    """True for an ``expect_failures`` entry that names a fault cause (``cause:...``)."""
    return name.startswith(CAUSE_PREFIX)


def check_name(name: str, expectation_names: Iterable[str]) -> str | None:
    """The report's name for an ``expect_failures`` entry (an expectation's ``name``
    becomes ``expect:<name>``; a fault cause stays ``cause:<kind>``), or None when
    no check or fault kind has that name."""
    if is_cause(name):
        return name if name[len(CAUSE_PREFIX):] in FAULT_CAUSES else None
    names = set(expectation_names)
    if name in names:
        return EXPECT_PREFIX + name
    if name.startswith(EXPECT_PREFIX) and name[len(EXPECT_PREFIX):] in names:
        return name
    if name in ALWAYS_ON_CHECKS or name in COURSE_CHECKS:
        return name
    return None


def latched_causes(faults: Iterable[Mapping[str, Any]]) -> set[str]:
    """``cause:<kind>`` for every fault a run latched (records ``{"t_s", "cause"}``
    with the cause as ``FaultCause.as_dict()``, as in report.json)."""
    return {CAUSE_PREFIX + str(f["cause"]["kind"]) for f in faults}


def observed_failures(failed_checks: Iterable[str], faults: Iterable[Mapping[str, Any]],
                      expected: Iterable[str]) -> set[str]:
    """What failed in a run, in ``expect_failures`` terms: the failed checks' names,
    plus the latched causes when ``expected`` names any cause."""
    failed = set(failed_checks)
    if any(is_cause(n) for n in expected):
        failed |= latched_causes(faults)
    return failed


__all__ = ["ALWAYS_ON_CHECKS", "CAUSE_PREFIX", "COURSE_CHECKS", "EXPECT_PREFIX", "FAULT_CAUSES",
           "check_name", "is_cause", "latched_causes",
           "observed_failures"]
