"""Shared pytest setup: hypothesis profiles (CI runs 500 examples per property, 100 for
the few whose example costs tens of milliseconds, nightly 10,000:
``tests/support/hypothesis_profiles.py``), the VM lane's hooks, and the check that no
test leaves a process behind (``tests/support/leak_check.py``)."""

from __future__ import annotations

import os
from collections.abc import Generator
from typing import Any

import pytest

# the Hypothesis profiles (dev, ci, nightly, mutation), loaded from HYPOTHESIS_PROFILE
from tests.support.hypothesis_profiles import register_and_load

# the session's end fails while a process started by a test is still running
from tests.support.leak_check import (  # noqa: F401 (a fixture and a hook, found by name)
    no_process_left_behind,
    pytest_runtest_protocol,
)

# ``procs``: the processes a test starts, ended (SIGKILL, with their groups) after it
from tests.support.processes import procs  # noqa: F401 (a fixture, found by name)


def pytest_configure(config: pytest.Config) -> None:
    """Load the Hypothesis profile before any test module is imported (their settings
    decorators read it)."""
    register_and_load()


#: set by scripts/vm-socketcan inside its VM: there a socketcan test must run, not skip
IN_VM_LANE = os.environ.get("QOLO_VM_LANE") == "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, Any, None]:
    """In the VM lane a skipped ``@pytest.mark.socketcan`` test is a failure: the lane
    exists so that these tests run (outside it they skip with their reason)."""
    outcome = yield
    report: pytest.TestReport = outcome.get_result()
    if IN_VM_LANE and report.skipped and item.get_closest_marker("socketcan") is not None:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"socketcan test skipped inside the VM lane: {reason}"


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """In the VM lane: each phase's outcome and duration, and a failure's text, written to
    the lane's artifacts at once (a lane that times out still tells what happened)."""
    folder = os.environ.get("QOLO_VM_ARTIFACTS")
    if not IN_VM_LANE or not folder:
        return
    with open(os.path.join(folder, "progress.txt"), "a", encoding="utf-8") as f:
        f.write(f"{report.nodeid} {report.when} {report.outcome} {report.duration:.1f} s\n")
        if report.failed:
            f.write(report.longreprtext + "\n\n")
