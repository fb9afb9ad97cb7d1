"""Negative scenarios name what must fail, and the golden reference is not optional.

A negative scenario (one that proves a check bites) lists in
``expect_failures`` the checks that must fail: its own expectations (by their
``name``, or ``expect:<name>``) and always-on checks (:data:`ALWAYS_ON_CHECKS`,
``golden`` included). It meets its verdict only when exactly those fail: a run
where golden drift alone, or another check, fails instead does not count.

A scenario without a golden reference file is an error (the ``golden`` check
fails) unless it says ``golden: none``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

#: every always-on check's name (hil.checks, hil.golden); a test pins this list to
#: the names the checks produce, so it cannot go stale
ALWAYS_ON_CHECKS: tuple[str, ...] = (
    "speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max",
    "accel.v", "accel.omega", "gate.v_ref", "gate.reverse_stop", "gate.standstill",
    "interlock.start",
    "stop.release", "stop.fault", "cycle.frames", "cycle.jitter", "watchdog.reaction",
    "watchdog.cause", "golden",
)
#: the course checks of a scenario on a named course (hil.course)
COURSE_CHECKS: tuple[str, ...] = ("course.gates", "course.markers", "course.lap_time")
EXPECT_PREFIX = "expect:"


def check_name(name: str, expectation_names: Iterable[str]) -> str | None:
    """The report's check name for an ``expect_failures`` entry (an expectation's
    ``name`` becomes ``expect:<name>``), or None when no check has that name."""
    names = set(expectation_names)
    if name in names:
        return EXPECT_PREFIX + name
    if name.startswith(EXPECT_PREFIX) and name[len(EXPECT_PREFIX):] in names:
        return name
    if name in ALWAYS_ON_CHECKS or name in COURSE_CHECKS:
        return name
    return None


def exactly_these_failed(failed: Sequence[str], expected: Sequence[str]) -> bool:
    """True when the set of failed check names is the expected set."""
    return set(failed) == set(expected)


__all__ = ["ALWAYS_ON_CHECKS", "COURSE_CHECKS", "EXPECT_PREFIX", "check_name", "exactly_these_failed"]
