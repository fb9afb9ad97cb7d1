"""pytest collection of scenario files: ``pytest scenarios/`` runs each YAML
scenario as a test item with the same verdicts as ``hil run``.

Registered as a pytest plugin (entry point ``pytest11``). Files ``*.yaml``
below a folder named ``scenarios`` are collected, except support files in
folders named ``vehicles`` or ``profiles`` (``hil.run.suite.SUPPORT_DIRS``). A negative scenario
(``expect_failures: [...]``) passes when exactly those checks fail (``hil.scenario.negative``).
Options: ``--hil-out DIR`` (outputs; default a folder ``hil0`` in pytest's own temporary
folders, which pytest removes after three more sessions, as it does ``tmp_path``),
``--hil-trace`` (also write Rerun traces, off by default for speed).

Each run's own CAN log is then checked as ``hil check-log --scenario`` would
(:func:`hil.capture.agreement.check_own_capture`): the item fails when the capture
gives another verdict than the run for a check both judge (``--hil-no-capture-check``
skips this).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from firmware_bridge.errors import QoloError


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("qolo-hil scenarios")
    group.addoption("--hil-out", default=None, help="folder for scenario outputs")
    group.addoption("--hil-trace", action="store_true", help="write Rerun traces too")
    group.addoption("--hil-no-capture-check", action="store_true",
                    help="do not check each run's own CAN log against its verdicts")


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    parts = file_path.parts
    if file_path.suffix in (".yaml", ".yml") and "scenarios" in parts:
        below = parts[len(parts) - parts[::-1].index("scenarios"):-1]
        # scenarios/process/ and pins/: written for ``hil run --dut process`` (wall clock,
        # the program as its own process; tests/hil/dut/test_process_dut.py and
        # tests/hil/dut/pins/test_dac_process.py run them)
        if not any(d in _SUPPORT_DIRS for d in below) and not set(below) & set(_PROCESS_DIRS):
            return ScenarioFile.from_parent(parent, path=file_path)
    return None


class ScenarioFile(pytest.File):
    def collect(self) -> Iterator[pytest.Item]:
        yield ScenarioItem.from_parent(self, name=self.path.stem)


class ScenarioFailure(Exception):
    """A scenario did not meet its expected verdict."""


class CaptureDisagrees(Exception):
    """The run's own CAN log, checked with ``hil check-log --scenario``, gave another
    verdict than the run for a check both judge."""


def _session_folder(config: pytest.Config) -> Path:
    """A folder for this session's scenario outputs: in pytest's temporary folders
    (``tmp_path_factory``), which pytest keeps for three sessions and then removes; a
    folder of its own, removed at the session's end, where pytest's tmpdir plugin is off
    (``-p no:tmpdir``). Each session once wrote to a new ``mkdtemp`` folder that nothing
    removed: 4,288 of them, 8.2 GB, in one machine's ``/tmp``."""
    factory = getattr(config, "_tmp_path_factory", None)   # the tmp_path_factory fixture's
    if factory is not None:
        return Path(factory.mktemp("hil"))
    folder = tempfile.mkdtemp(prefix="hil-")
    config.add_cleanup(lambda: shutil.rmtree(folder, ignore_errors=True))
    return Path(folder)


class ScenarioItem(pytest.Item):
    def runtest(self) -> None:
        from hil.run.runner import RunOptions, run_scenario_file, scenario_meets_expectation

        out_root = self.config.getoption("--hil-out")
        if out_root is None:
            out_root = self.config.stash.get(_OUT_KEY, None)
            if out_root is None:
                out_root = self.config.stash[_OUT_KEY] = str(_session_folder(self.config))
        rel = self.path.with_suffix("").parts[-3:]
        out = Path(out_root) / "__".join(rel)
        opts = RunOptions(trace=bool(self.config.getoption("--hil-trace")))
        res = run_scenario_file(self.path, out, opts)
        self.user_properties.append(("verdict", res.verdict))
        if not scenario_meets_expectation(res):
            raise ScenarioFailure(res)
        log = res.outputs.get("can_log")
        if log and not self.config.getoption("--hil-no-capture-check"):
            from hil.capture.agreement import check_own_capture
            from hil.scenario.load import load_scenario

            agreement = check_own_capture(load_scenario(self.path), res.checks, Path(log))
            self.user_properties.append(("capture", agreement.summary()))
            if not agreement.ok:
                raise CaptureDisagrees(agreement.summary())

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> Any:
        if isinstance(excinfo.value, ScenarioFailure):
            res = excinfo.value.args[0]
            lines = [f"scenario {res.name}: verdict {res.verdict}, expected {res.expected_verdict}"]
            for c in res.checks:
                if c.verdict != "pass":
                    lines.append(f"  {c.name}: {c.verdict} at t={c.t_s} s: {c.detail}")
            if res.error:
                lines.append(res.error)
            return "\n".join(lines)
        if isinstance(excinfo.value, CaptureDisagrees):
            return f"{self.path}: its own CAN log disagrees with the run: {excinfo.value}"
        if isinstance(excinfo.value, QoloError):
            return f"{self.path}: {excinfo.value}"
        return super().repr_failure(excinfo)

    def reportinfo(self) -> tuple[Path, int, str]:
        return self.path, 0, f"scenario: {self.name}"


_OUT_KEY = pytest.StashKey[str]()
#: as hil.run.suite.SUPPORT_DIRS (not imported here: the plugin loads before hil is needed)
_SUPPORT_DIRS = ("vehicles", "profiles")
#: as hil.run.suite.PROCESS_DIRS (likewise not imported)
_PROCESS_DIRS = ("process", "pins")
