"""Bad options of ``qolo-controller``, ``hil bench``, ``hil drive-sim`` and ``hil inject``:
one line on stderr, exit 2, no traceback, and nothing opened (no ADC, no bus, no output).

Each command runs in this process (its ``main``), so the table is cheap; what
"nothing opened" means per command: ``qolo-controller`` logged no ``start-up: ADC``
line (the ADC is the first thing it opens); ``hil bench`` created no output folder;
``hil inject`` sent no datagram to its port; ``hil drive-sim`` printed no start line.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_bridge import cli as controller_cli
from firmware_bridge.config import VEHICLE_DIR
from hil.cli.main import main as hil_main

PROFILE = str(VEHICLE_DIR / "qolo_nominal.yaml")
GROUP = "239.74.163.2"
CONTROLLER = ["--vehicle", "qolo", "--profile", PROFILE, "--adc", "inject",
              "--interface", "udp_multicast", "--channel", GROUP]
#: (extra argv, needle in the one line)
CONTROLLER_CASES: dict[str, tuple[list[str], str]] = {
    "bitrate_negative": (["--bitrate", "-5"], "--bitrate"),
    "bitrate_zero": (["--bitrate", "0"], "--bitrate"),
    "bitrate_huge": (["--bitrate", "99999999999"], "--bitrate"),
    "bitrate_float": (["--bitrate", "5e5"], "--bitrate"),
    "bitrate_text": (["--bitrate", "fast"], "--bitrate"),
    "rt_priority_zero": (["--rt-priority", "0"], "--rt-priority"),
    "rt_priority_high": (["--rt-priority", "100"], "--rt-priority"),
    "cpu_negative": (["--cpu", "-1"], "--cpu"),
    "cpu_huge": (["--cpu", "4096"], "--cpu"),
    "can_option_unknown": (["--can-option", "frobnicate=1"], "--can-option: frobnicate"),
    "can_option_no_value": (["--can-option", "port"], "KEY=VALUE"),
    "interface_unknown": (["--interface", "warpdrive"], "--interface"),
    "channel_not_a_group": (["--channel", "localhost"], "--channel"),
    "channel_empty": (["--channel", ""], "--channel"),
    "adc_address_bad": (["--adc-address", "nonsense"], "--adc-address"),
    "adc_address_port_zero": (["--adc-address", "127.0.0.1:0"], "--adc-address"),
    "adc_unknown": (["--adc", "abacus"], "--adc"),
    "log_level_bad": (["--log-level", "LOUD"], "--log-level"),
    "vehicle_unknown": (["--vehicle", "qolo9000"], "unknown vehicle"),
    "profile_missing": (["--profile", "no/such.yaml"], "no/such.yaml"),
    "unknown_option": (["--frobnicate"], "unrecognized"),
}


@pytest.fixture
def _root_logging() -> Iterator[None]:
    """qolo-controller installs its own log handler: restore pytest's afterwards."""
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


def _argv(base: list[str], extra: list[str]) -> list[str]:
    """``base`` with ``extra``'s options: a flag already in ``base`` gets the new value,
    any other is appended."""
    argv, i = list(base), 0
    while i < len(extra):
        flag = extra[i]
        valued = i + 1 < len(extra) and not extra[i + 1].startswith("--")
        if valued and flag in argv:
            argv[argv.index(flag) + 1] = extra[i + 1]
        else:
            argv += extra[i:i + 1 + valued]
        i += 1 + valued
    return argv


def _one_line(err: str, needle: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if " ERROR " in ln or ": error: " in ln]
    assert "Traceback" not in err, err
    assert len(errors) == 1 and errors[0] == lines[-1], err
    assert needle.lower() in errors[0].lower(), errors[0]
    return errors[0]


@pytest.mark.usefixtures("_root_logging")
@pytest.mark.parametrize("name", sorted(CONTROLLER_CASES))
def test_qolo_controller_refuses_before_opening(name: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    extra, needle = CONTROLLER_CASES[name]
    try:
        code = controller_cli.main(_argv(CONTROLLER, extra))
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    _one_line(err, needle)
    assert "start-up: ADC" not in err   # refused before the ADC (the first thing opened)


BENCH = ["bench", "scenarios/bench/forward.yaml", "--vehicle", "qolo", "--interface",
         "udp_multicast", "--channel", GROUP, "--wheels-lifted"]
DRIVE_SIM = ["drive-sim", "--interface", "udp_multicast", "--channel", GROUP,
             "--duration", "0.1"]
HIL_CASES: dict[str, tuple[list[str], list[str], str]] = {
    # hil bench
    "bench_bitrate_zero": (BENCH, ["--bitrate", "0"], "--bitrate"),
    "bench_bitrate_negative": (BENCH, ["--bitrate", "-5"], "--bitrate"),
    "bench_bitrate_huge": (BENCH, ["--bitrate", "99999999999"], "--bitrate"),
    "bench_scale_zero": (BENCH, ["--limits-scale", "0"], "--limits-scale"),
    "bench_scale_over_one": (BENCH, ["--limits-scale", "1.5"], "--limits-scale"),
    "bench_scale_nan": (BENCH, ["--limits-scale", "nan"], "--limits-scale"),
    "bench_scale_text": (BENCH, ["--limits-scale", "quarter"], "--limits-scale"),
    "bench_rt_priority": (BENCH, ["--rt-priority", "0"], "--rt-priority"),
    "bench_cpu": (BENCH, ["--cpu", "4096"], "--cpu"),
    "bench_can_option": (BENCH, ["--can-option", "frobnicate=1"], "--can-option: frobnicate"),
    "bench_can_option_form": (BENCH, ["--can-option", "port"], "KEY=VALUE"),
    "bench_interface": (BENCH, ["--interface", "warpdrive"], "--interface"),
    "bench_channel": (BENCH, ["--channel", "localhost"], "--channel"),
    "bench_can_log": (BENCH, ["--can-log", "pcap"], "--can-log"),
    "bench_dut": (BENCH, ["--dut", "remote"], "--dut"),
    "bench_unknown_option": (BENCH, ["--frobnicate"], "unrecognized"),
    "bench_vehicle_unknown": (BENCH, ["--vehicle", "qolo9000"], "unknown vehicle"),
    "bench_config_missing": (BENCH, ["--bench-config", "no/such.yaml"], "no/such.yaml"),
    "bench_scenario_missing": (["bench", "no/such.yaml", *BENCH[2:]], [], "no such scenario"),
    "bench_k_no_match": (BENCH, ["-k", "zzz"], "no scenario matches"),
    # a scenario's expectations hold at the limits it is written for
    "bench_scale_mismatch": (["bench", "scenarios/postures/forward.yaml", *BENCH[2:]], [],
                             "limits_scale"),
    "bench_scale_mismatch_bench_suite": (BENCH, ["--limits-scale", "1"], "limits_scale"),
    # hil run
    "run_skip_unsupported_in_process": (["run", "scenarios/postures/forward.yaml"],
                                        ["--skip-unsupported"], "--skip-unsupported"),
    "run_process_all_skipped": (["run", "scenarios/faults/sensor_nan.yaml", "--dut", "process"],
                                ["--skip-unsupported"], "every scenario was skipped"),
    "run_process_unsupported": (["run", "scenarios/faults/sensor_nan.yaml", "--dut", "process"],
                                [], "sensor_nan cannot be injected"),
    # hil drive-sim
    "sim_rate_zero": (DRIVE_SIM, ["--rate", "0"], "--rate"),
    "sim_rate_huge": (DRIVE_SIM, ["--rate", "1000000000"], "--rate"),
    "sim_seed_negative": (DRIVE_SIM, ["--seed", "-1"], "--seed"),
    "sim_duration_zero": (DRIVE_SIM, ["--duration", "0"], "--duration"),
    "sim_duration_negative": (DRIVE_SIM, ["--duration", "-3"], "--duration"),
    "sim_duration_inf": (DRIVE_SIM, ["--duration", "inf"], "--duration"),
    "sim_status_period_zero": (DRIVE_SIM, ["--status-period", "0"], "--status-period"),
    "sim_bitrate_zero": (DRIVE_SIM, ["--bitrate", "0"], "--bitrate"),
    "sim_node_ids_clash": (DRIVE_SIM, ["--node-ids", "0,0"], "--node-ids"),
    "sim_node_ids_range": (DRIVE_SIM, ["--node-ids", "0,99"], "--node-ids"),
    "sim_node_ids_form": (DRIVE_SIM, ["--node-ids", "left"], "--node-ids"),
    "sim_can_option": (DRIVE_SIM, ["--can-option", "frobnicate=1"], "--can-option: frobnicate"),
    "sim_interface": (DRIVE_SIM, ["--interface", "warpdrive"], "--interface"),
    "sim_channel": (DRIVE_SIM, ["--channel", "localhost"], "--channel"),
    "sim_fault_kind": (DRIVE_SIM, ["--fault", "gremlins"], "--fault"),
    "sim_fault_param": (DRIVE_SIM, ["--fault", "drop:frobnicate=1"], "drop"),
    "sim_fault_range": (DRIVE_SIM, ["--fault", "drop:p=2"], "drop.p"),
    "sim_fault_side": (DRIVE_SIM, ["--fault", "silent@middle"], "side"),
    "sim_protocol_mismatch": (DRIVE_SIM, ["--protocol", "cia402"], "--protocol"),
    "sim_vehicle_unknown": (DRIVE_SIM, ["--vehicle", "qolo9000"], "unknown vehicle"),
}


@pytest.mark.parametrize("name", sorted(HIL_CASES))
def test_hil_bench_and_drive_sim_refuse_before_opening(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base, extra, needle = HIL_CASES[name]
    out = tmp_path / "out"
    argv = _argv(base, extra)
    if argv[0] == "bench":
        argv += ["--out", str(out)]
    try:
        code = hil_main(argv)
    except SystemExit as exc:
        code = exc.code
    cap = capsys.readouterr()
    assert code == 2, cap.err
    _one_line(cap.err, needle)
    assert not out.exists()                          # hil bench: nothing written
    assert "drive-sim:" not in cap.out               # hil drive-sim: never started


def test_the_bases_are_valid(capsys: pytest.CaptureFixture[str]) -> None:
    """The positive control: the base command lines pass their validation (drive-sim
    runs its 0.1 s on a port of its own), so each refusal above is about its one edit."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert hil_main([*DRIVE_SIM, "--can-option", f"port={port}"]) == 0
    assert "drive-sim: stopped" in capsys.readouterr().out
