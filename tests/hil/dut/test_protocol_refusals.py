"""Process mode reads the drive protocols it has a decoder for (ODrive CAN Simple and
CiA 402, hil/dut/drive_frames/); a vehicle of any other protocol is refused in one line
naming the protocol and the mode, never observed as if it were one of those; ``hil bench
--dut process`` reads both protocols' start-up and stop traffic."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.dut.bus_observer import BusObserver, drive_traffic, observer_unsupported
from hil.dut.drive_frames import traffic_unsupported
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


def test_the_bench_reads_both_protocols_traffic_and_refuses_another() -> None:
    # hil bench --dut process judges each drive's start-up and stop from its traffic
    assert traffic_unsupported(load_vehicle("qolo")) is None
    assert traffic_unsupported(CIA) is None
    why = traffic_unsupported(UNREAD)
    assert why is not None and "drive.protocol acme" in why and "\n" not in why


@pytest.mark.parametrize(("name", "kind"), [
    ("stays_switch_on_disabled", "drive_stays_disabled"),
    ("sdo_abort_at_startup", "drive_sdo_abort"),
    ("boots_in_another_mode", "drive_wrong_mode")])
def test_a_drive_whose_startup_fails_is_refused_in_process_mode(name: str, kind: str) -> None:
    # the program exits 1 when a drive's start-up fails (tests/firmware_bridge/
    # test_program.py): the scenario's latched fault after it exists only in-process
    scn = load_scenario(REPO / "scenarios" / "cia402" / "faults" / f"{name}.yaml")
    why = process_unsupported(scn)
    assert why is not None and why.startswith(f"faults: {kind}")
    assert "exit 1" in why and why.endswith("(in-process only)") and "\n" not in why


@pytest.mark.parametrize(("name", "why"), [
    ("closed_loop/figure8_torso", "rider: closed_loop"),
    ("closed_loop/figure8_joystick", "rider: closed_loop"),
    ("negative/figure8_swapped_turns", "rider: closed_loop")])
def test_a_closed_loop_rider_is_refused_in_process_mode(name: str, why: str) -> None:
    # it steers from the pose in the rig's simulated time; the injection sends a stimulus
    # made before the run, and the course checks it is judged by are in-process only:
    # run anyway, it passed without them (figure8_swapped_turns, expected to fail, passed)
    got = process_unsupported(load_scenario(REPO / "scenarios" / f"{name}.yaml"))
    assert got is not None and got.startswith(why) and got.endswith("(in-process only)")


def test_a_named_course_without_a_closed_loop_rider_is_refused_in_process_mode(
        tmp_path: Path) -> None:
    src = (REPO / "scenarios" / "postures" / "forward.yaml").read_text(encoding="utf-8")
    p = tmp_path / "forward_on_a_course.yaml"
    p.write_text(src.rstrip("\n") + "\ncourse: figure8\n", encoding="utf-8")
    plain = load_scenario(REPO / "scenarios" / "postures" / "forward.yaml")
    assert process_unsupported(plain) is None
    got = process_unsupported(load_scenario(p))
    assert got == "course: figure8: the course checks (gates, lap time) are judged in-process only"
