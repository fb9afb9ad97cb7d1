"""scripts/test's passes: ``--wallclock only|none`` selects each side of the
``wallclock`` mark, ``realtime|rest`` split the marked ones by ``realtime=False``, and a
test that watches the wall clock carries the mark."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
#: what makes a test depend on the wall clock: a real-time clock, a real socket, a
#: program or simulator in another process (Popen, or tests/support/processes.py's start)
WALL_CLOCK = re.compile(r'WallClock\(|interface="udp_multicast"|"--realtime"|Popen\('
                        r'|(?<![\w.])start\(\[|(?<![\w.])started\('
                        r'|"drive-sim", "--interface"|controller_cmd\(')


def _collect(*args: str) -> list[str]:
    cp = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                         "-p", "no:cacheprovider", *args], cwd=TESTS.parent,
                        capture_output=True, text=True, timeout=120, check=False)
    assert cp.returncode == 0, cp.stdout + cp.stderr
    return [ln for ln in cp.stdout.splitlines() if "::" in ln]


def test_wallclock_only_and_none_split_the_tests() -> None:
    files = ["tests/firmware_bridge/test_scheduler.py", "tests/firmware_bridge/test_intent.py"]
    every, only, none = _collect(*files), _collect("--wallclock", "only", *files), \
        _collect("--wallclock", "none", *files)
    assert only and none
    assert sorted(only + none) == sorted(every)
    assert all(t.startswith("tests/firmware_bridge/test_scheduler.py") for t in only)
    assert all(t.startswith("tests/firmware_bridge/test_intent.py") for t in none)
    # the option exists whatever the paths: the scenarios alone (the root conftest.py)
    assert _collect("--wallclock", "none", "scenarios/postures")


def test_realtime_and_rest_split_the_wallclock_tests() -> None:
    """scripts/test's passes 2 and 3: the marked tests that may start SCHED_FIFO
    processes, then those marked ``wallclock(realtime=False)``; together exactly the
    marked ones, none twice."""
    files = ["tests/firmware_bridge/test_scheduler.py", "tests/hil/cli/test_cli_run.py",
             "tests/firmware_bridge/test_intent.py"]
    only = _collect("--wallclock", "only", *files)
    realtime, rest = (_collect("--wallclock", "realtime", *files),
                      _collect("--wallclock", "rest", *files))
    assert realtime and rest
    assert sorted(realtime + rest) == sorted(only)
    assert all(t.startswith("tests/firmware_bridge/test_scheduler.py") for t in realtime)
    assert all(t.startswith("tests/hil/cli/test_cli_run.py") for t in rest)


def _marked(decorators: list[ast.expr]) -> bool:
    return any("wallclock" in ast.unparse(d) for d in decorators)


def test_every_test_that_watches_the_wall_clock_is_marked() -> None:
    unmarked = []
    for path in sorted(TESTS.rglob("test_*.py")):
        src = path.read_text(encoding="utf-8")
        # marked, or run in a lane of their own (the Ray step, the SocketCAN VM)
        if re.search(r"^pytestmark = .*(wallclock|ray|socketcan)", src, re.MULTILINE):
            continue
        for node in ast.walk(ast.parse(src)):
            if (isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
                    and WALL_CLOCK.search(ast.get_source_segment(src, node) or "")
                    and not _marked(node.decorator_list)):
                unmarked.append(f"{path.name}::{node.name}")
    assert not unmarked, f"watch the wall clock without @pytest.mark.wallclock: {unmarked}"
