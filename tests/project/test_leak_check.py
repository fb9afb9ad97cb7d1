"""The session's check that no test leaves a process behind (``tests/support/leak_check.py``),
run on small test files in a pytest of their own: a process a test started and did not
end, and one orphaned by a child that exited, fail the session with their command lines
and the tests that left them, and are killed; processes ended by their fixture do not."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SLEEPER = "import sys, time; time.sleep(float(sys.argv[1]))"
LEAKY = f'''
import subprocess, sys
SLEEPER = {SLEEPER!r}

def test_forgets_its_child(tmp_path_factory):
    p = subprocess.Popen([sys.executable, "-c", SLEEPER, "600.25"])
    (tmp_path_factory.getbasetemp() / "pids").open("a").write(f"{{p.pid}}\\n")

def test_child_orphans_a_grandchild(tmp_path_factory):
    # the child starts a grandchild (not on its output pipes) and exits: it is orphaned
    code = ("import subprocess, sys; "
            f"p = subprocess.Popen([sys.executable, '-c', {{SLEEPER!r}}, '600.5'], "
            "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); print(p.pid)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    (tmp_path_factory.getbasetemp() / "pids").open("a").write(out)

def test_runs_a_child_to_its_end():
    # a child the test waits for is no leak: not named below
    assert subprocess.run([sys.executable, "-c", SLEEPER, "0"], check=False).returncode == 0
'''
TIDY = f'''
import subprocess, sys
import pytest

@pytest.fixture
def child():
    p = subprocess.Popen([sys.executable, "-c", {SLEEPER!r}, "600"])
    yield p
    p.terminate()
    p.wait(10)

def test_uses_a_child(child):
    assert child.poll() is None
'''


def _pytest(folder: Path, source: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    (folder / "test_it.py").write_text(source)
    base = folder / "tmp"
    cp = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                         "-p", "tests.support.leak_check", f"--basetemp={base}", "test_it.py"],
                        cwd=folder, capture_output=True, text=True, timeout=120, check=False,
                        env={**os.environ, "PYTHONPATH": str(REPO), "QOLO_LEAK_SETTLE_S": "0.5"})
    return cp, base


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_a_leaked_and_an_orphaned_process_fail_the_session(tmp_path: Path) -> None:
    cp, base = _pytest(tmp_path, LEAKY)
    out = cp.stdout + cp.stderr
    assert cp.returncode == 1, out
    assert "2 passed" not in out and "3 passed, 1 error" in out, out
    assert "2 process(es) left behind by the tests (killed now)" in out, out
    assert "600.25`, left by test_it.py::test_forgets_its_child" in out, out
    assert "600.5`, left by test_it.py::test_child_orphans_a_grandchild" in out, out
    assert "left by test_it.py::test_runs_a_child_to_its_end" not in out, out
    pids = [int(x) for x in (base / "pids").read_text().split()]
    assert len(pids) == 2
    end = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < end:
        time.sleep(0.05)
    assert not any(_alive(p) for p in pids), "the check did not end what was left"


def test_a_fixture_that_ends_its_process_passes(tmp_path: Path) -> None:
    cp, _ = _pytest(tmp_path, TIDY)
    assert cp.returncode == 0, cp.stdout + cp.stderr
    assert "left behind" not in cp.stdout
