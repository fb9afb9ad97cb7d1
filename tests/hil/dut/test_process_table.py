"""Process mode's pure pieces: the wheel speeds its pose integrates
(hil/dut/process/table.py) and the vehicle file it writes for the program."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.config import load_vehicle
from hil.dut.process import write_vehicle_file
from hil.dut.process.table import pose_wheels


def _cols(t: list[float], left: list[float], right: list[float]) -> dict[str, np.ndarray]:
    return {"t_s": np.array(t), "wheel_left_meas_radps": np.array(left),
            "wheel_right_meas_radps": np.array(right)}


def test_external_drives_the_measured_speeds() -> None:
    cols = _cols([0.0, 0.002], [1.0, 2.0], [3.0, 4.0])
    wl, wr = pose_wheels(cols, None)
    assert wl.tolist() == [1.0, 2.0] and wr.tolist() == [3.0, 4.0]


def test_simulated_drives_their_own_speeds_last_at_or_before_each_row() -> None:
    # the bus holds a silent drive's last feedback (5 rad/s); its simulated wheel stopped
    cols = _cols([0.0, 0.010, 0.020, 0.030], [5.0] * 4, [5.0] * 4)
    true = [(0.001, 5.0, 5.0), (0.015, 5.0, 0.0), (0.020, 0.0, 0.0)]
    wl, wr = pose_wheels(cols, true)
    assert wl.tolist() == [0.0, 5.0, 0.0, 0.0]     # nothing before the first record
    assert wr.tolist() == [0.0, 5.0, 0.0, 0.0]


def test_no_record_at_all_is_standing_still() -> None:
    wl, wr = pose_wheels(_cols([0.0, 0.1], [2.0, 2.0], [2.0, 2.0]), [])
    assert wl.tolist() == [0.0, 0.0] and wr.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("name", ["qolo", "qolo_cia402"])
def test_the_written_vehicle_file_loads_back_equal(tmp_path: Path, name: str) -> None:
    # the program loads it strictly: a key left out (a None one) would be refused
    v = load_vehicle(name)
    assert load_vehicle(write_vehicle_file(v, tmp_path / "dut_vehicle.yaml")) == v
