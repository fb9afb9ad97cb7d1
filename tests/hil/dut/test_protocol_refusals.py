"""Process mode reads the drive protocols it has a decoder for (ODrive CAN Simple and
CiA 402, hil/dut/drive_frames/); a vehicle of any other protocol is refused in one line
naming the protocol and the mode, never observed as if it were one of those. ``hil bench
--dut process`` judges the drives' start-up and stop sequence as ODrive CAN Simple only,
so it refuses a CiA 402 vehicle (exit 2, nothing written)."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.cli.main import main
from hil.dut.bus_observer import BusObserver, drive_traffic, observer_unsupported
from hil.dut.process import process_unsupported
from hil.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[3]
CIA_SCENARIO = REPO / "scenarios" / "cia402" / "postures" / "forward.yaml"
ODRIVE_SCENARIO = REPO / "scenarios" / "process" / "forward.yaml"
CIA = load_vehicle("qolo_cia402")
#: a drive protocol no decoder reads (an installed package could register one)
UNREAD = CIA.model_copy(update={"drive": CIA.drive.model_copy(update={"protocol": "acme"})})


def _one_line(err: str, protocol: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert protocol in lines[0] and "--dut process" in lines[0], lines[0]
    return lines[0]


def test_the_observer_reads_both_protocols_and_refuses_another() -> None:
    assert observer_unsupported(load_vehicle("qolo")) is None
    assert observer_unsupported(CIA) is None
    why = observer_unsupported(UNREAD)
    assert why is not None and "drive.protocol acme" in why and "--dut process" in why
    assert "odrive_can_simple, cia402" in why
    for build in (lambda: BusObserver(UNREAD), lambda: drive_traffic([], UNREAD, 0.0)):
        with pytest.raises(ConfigError) as info:
            build()
        _one_line(str(info.value), "acme")


def test_process_mode_takes_a_cia402_scenario() -> None:
    assert process_unsupported(load_scenario(ODRIVE_SCENARIO)) is None
    assert process_unsupported(load_scenario(CIA_SCENARIO)) is None


def test_hil_bench_dut_process_refuses_cia402(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["bench", str(CIA_SCENARIO), "--dut", "process", "--vehicle", "qolo_cia402",
               "--interface", "virtual", "--channel", "refused", "--wheels-lifted",
               "--out", str(tmp_path / "x")])
    assert rc == 2
    line = _one_line(capsys.readouterr().err, "cia402")
    assert line.startswith("hil bench: error: ") and "hil bench --dut process" in line
    assert "start-up and stop checks" in line
    assert not (tmp_path / "x").exists()


def test_a_drive_that_never_comes_up_is_refused_in_process_mode() -> None:
    # the program exits 1 at drive.startup_timeout_s (a drive did not come up): the
    # scenario's latched fault after it exists only in-process
    scn = load_scenario(REPO / "scenarios" / "cia402" / "faults" / "stays_switch_on_disabled.yaml")
    why = process_unsupported(scn)
    assert why is not None and why.startswith("faults: drive_stays_disabled")
    assert "exit 1" in why and why.endswith("(in-process only)") and "\n" not in why
