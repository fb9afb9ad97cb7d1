"""``hil run --dut process --stimulus dac``: a process scenario and a pin fault through the
emulated DAC, analog path and ADS1256 under the program's own ``--adc ads1256`` driver;
the trace's pin series and pins.csv show what the bench scripted and the ADC read."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest

from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.host_stall import rerun_if_stalled
from tests.support.processes import run
from tests.support.timing_checks import PROCESS_TIMING

pytestmark = pytest.mark.wallclock

REPO = Path(__file__).resolve().parents[4]
#: scripted and read agree this closely on a settled, unfaulted conversion (mV): the
#: DAC's LSB, its zero-code error, the path's noise
AGREE_MV = 2.0


def test_scenarios_through_the_electrical_chain(tmp_path: Path) -> None:
    why = udp_multicast_unusable(unique_udp_group(0x29))
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")

    def attempt(n: int) -> tuple[Path, str, dict]:
        out = tmp_path / ("out" if n == 0 else "out_rerun")
        r = run([sys.executable, "-m", "hil.cli.main", "run", "--dut", "process",
                 "--stimulus", "dac", str(REPO / "scenarios/process/forward.yaml"),
                 str(REPO / "scenarios/pins/pin_short_reference.yaml"), "--out", str(out),
                 "-q"], 600, cwd=REPO, text=True)
        return out, r.stderr, json.loads((out / "report.json").read_text())

    def untimed_failures(report: dict) -> dict[str, set[str]]:
        return {s["name"]: ({c["name"] for c in s["checks"] if c["verdict"] == "fail"}
                            - PROCESS_TIMING)
                for s in report["scenarios"]}

    # a run that fails other than on timing while the host stalled is run once more
    # (tests/support/host_stall.py), and that run is the one judged
    out, stderr, report = rerun_if_stalled(
        attempt, lambda a: not any(untimed_failures(a[2]).values()),
        "hil run --dut process --stimulus dac")
    results = {s["name"]: s for s in report["scenarios"]}
    assert not any(untimed_failures(report).values()), (untimed_failures(report),
                                                        stderr[-2000:])
    checks = {c["name"]: c for c in results["pin_short_reference"]["checks"]}
    assert checks["pins.stop.pin_short_reference"]["verdict"] == "pass"
    assert "sensor_saturated" in checks["pins.stop.pin_short_reference"]["detail"]
    rows = list(csv.DictReader((out / "forward" / "pins.csv").open()))
    assert {r["channel"] for r in rows} == {"fsr1", "fsr2", "fsr3", "fsr4", "fsr5",
                                            "thumb_left", "thumb_right"}
    steady = [r for r in rows if 3.7 <= float(r["t_s"]) <= 4.4]
    off = [abs(float(r["read_mv"]) - float(r["scripted_mv"])) for r in steady]
    assert steady and sorted(off)[len(off) // 2] < AGREE_MV
    assert results["forward"]["outputs"]["pins"] == str(out / "forward" / "pins.csv")
