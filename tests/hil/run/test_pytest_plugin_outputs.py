"""Where ``pytest scenarios/`` writes a scenario's outputs without ``--hil-out``: in pytest's
own temporary folders (kept for three sessions, then removed), never in a new folder of
the system's temporary folder that nothing removes (4,288 such folders, 8.2 GB, were
found in one machine's /tmp)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[3]
SCENARIO = REPO / "scenarios" / "postures" / "forward.yaml"


def _session(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, tmp: Path,
             *args: str) -> pytest.RunResult:
    (pytester.path / "scenarios").mkdir()
    shutil.copy(SCENARIO, pytester.path / "scenarios" / SCENARIO.name)
    golden = SCENARIO.with_suffix(".golden.npz")
    if golden.exists():
        shutil.copy(golden, pytester.path / "scenarios" / golden.name)
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    return pytester.runpytest_subprocess("-p", "no:cacheprovider", "-q", *args, "scenarios")


def test_outputs_go_to_pytests_temporary_folders(pytester: pytest.Pytester,
                                                 monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path) -> None:
    base = tmp_path / "base"
    result = _session(pytester, monkeypatch, tmp_path / "tmp", "--basetemp", str(base))
    result.assert_outcomes(passed=1)
    runs = list(base.glob("hil0/*/signals.csv"))
    assert len(runs) == 1, sorted(str(p) for p in base.rglob("*"))[:20]
    assert list((tmp_path / "tmp").iterdir()) == []   # nothing left beside pytest's own


def test_without_pytests_temporary_folders_the_outputs_are_removed_at_the_end(
        pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    result = _session(pytester, monkeypatch, tmp_path / "tmp", "-p", "no:tmpdir")
    result.assert_outcomes(passed=1)
    assert list((tmp_path / "tmp").iterdir()) == []
