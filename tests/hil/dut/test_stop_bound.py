"""The bench's bound on a program's stop (``hil.dut.process.setup.stop_within_s``): the
bench config's ``observation.program_stop_timeout_s`` plus the vehicle's
``recorder.close_timeout_s`` when it records (the program waits that long for its
recorder before it exits: a bench bound at or below it killed a program doing what it
was built to do, in the VM lane under load)."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.checks.bench import BenchParams, load_bench_params
from hil.dut.process.setup import stop_within_s

REPO = Path(__file__).resolve().parents[3]


def test_the_bound_adds_the_recorders_close_bound_only_when_it_records() -> None:
    qolo = load_vehicle("qolo")
    assert stop_within_s(qolo, BenchParams()) == 10.0 + qolo.recorder.close_timeout_s == 20.0
    off = qolo.model_copy(update={"recorder": qolo.recorder.model_copy(
        update={"enabled": False, "close_timeout_s": 99.0})})
    assert stop_within_s(off, BenchParams()) == 10.0


def test_the_vm_lane_bound_is_above_its_vehicles_recorder_bounds() -> None:
    vm = load_vehicle("qolo_vm")
    params = load_bench_params(REPO / "tests" / "vm" / "bench_vm.yaml")
    assert vm.recorder.close_timeout_s == 60.0 and vm.recorder.start_timeout_s == 120.0
    assert stop_within_s(vm, params) == 90.0 > vm.recorder.close_timeout_s


@pytest.mark.parametrize("bad", ["0", "-1", "601", "'10'", ".nan"])
def test_a_bad_program_stop_timeout_is_refused_naming_the_file_and_key(
        tmp_path: Path, bad: str) -> None:
    f = tmp_path / "bench.yaml"
    f.write_text(f"observation:\n  program_stop_timeout_s: {bad}\n")
    with pytest.raises(ConfigError) as err:
        load_bench_params(f)
    text = str(err.value)
    assert str(f) in text and "observation.program_stop_timeout_s" in text
    assert "\n" not in text
