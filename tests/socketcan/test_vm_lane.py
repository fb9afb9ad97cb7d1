"""The SocketCAN VM lane's rule (tests/conftest.py): inside the lane a skipped
``@pytest.mark.socketcan`` test is a failure; outside it the skip stays a skip."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[2]
CONFTEST = (REPO / "tests" / "conftest.py").read_text()
TESTS = """
import pytest

@pytest.mark.socketcan
@pytest.mark.skipif(True, reason="no vcan0 here")
def test_needs_vcan():
    pass

@pytest.mark.skipif(True, reason="unrelated")
def test_other_skip():
    pass

@pytest.mark.socketcan
def test_runs():
    pass
"""


@pytest.mark.parametrize("in_lane", [False, True])
def test_a_socketcan_skip_fails_only_inside_the_lane(pytester: pytest.Pytester,
                                                     monkeypatch: pytest.MonkeyPatch,
                                                     in_lane: bool) -> None:
    if in_lane:
        monkeypatch.setenv("QOLO_VM_LANE", "1")
    else:
        monkeypatch.delenv("QOLO_VM_LANE", raising=False)
    monkeypatch.setenv("PYTHONPATH", str(REPO))   # the conftest imports tests.support
    pytester.makeini("[pytest]\nmarkers =\n    socketcan: needs a kernel with AF_CAN\n")
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(test_lane=TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rfs")
    if in_lane:
        # a skip in setup (skipif) becomes an error, one in the call a failure: not a pass
        outcomes = result.parseoutcomes()
        assert outcomes.get("failed", 0) + outcomes.get("errors", 0) == 1, outcomes
        assert outcomes["passed"] == 1 and outcomes["skipped"] == 1, outcomes
        assert result.ret != 0
        result.stdout.fnmatch_lines(["*socketcan test skipped inside the VM lane*no vcan0 here*"])
    else:
        result.assert_outcomes(passed=1, skipped=2)
        assert result.ret == 0
