"""The shipped ADS1256 driver, unmodified, in a process of its own whose ``spidev`` and
``gpiod`` are the bench's stand-ins (hil/sim/pins/shim): the pin voltages the bench
writes arrive as the samples the driver publishes, and every conversion is logged
with its time (the per-channel skew of the multiplexer cycle)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.config import load_vehicle
from hil.sim.pins.ads1256 import T18_MS
from hil.sim.pins.config import AnalogPathConfig, ChannelAnalog
from hil.sim.pins.device import ENV_CONFIG, ShimConfig
from hil.sim.pins.shared import PinsShared

ROOT = Path(__file__).resolve().parents[4]
VEHICLE = ROOT / "scenarios/process/vehicles/qolo_process.yaml"
SHIM = ROOT / "hil/sim/pins/shim"

PROGRAM = """
import sys, time, json
from firmware_bridge.config import load_vehicle
from firmware_bridge.adc.ads1256 import Ads1256Adc
from firmware_bridge.clock import WallClock
v = load_vehicle(sys.argv[1])
cfg = v.adc_driver.ads1256
adc = Ads1256Adc.open_device(cfg, v.channels, WallClock(200000), scan_period_ns=10**9 // 150)
time.sleep(0.4)
s = adc.read(adc._now_ns())
print(json.dumps({"values": list(s.values), **adc.figures()}))
adc.close()
"""


@pytest.mark.wallclock
def test_shipped_driver_reads_the_pins(tmp_path: Path) -> None:
    import json

    ads = load_vehicle(VEHICLE).adc_driver.ads1256
    assert ads is not None
    shared = PinsShared.create(tmp_path / "pins.shm")
    pins_mv = [300.0 + 500.0 * i for i in range(8)]
    shared.write_dac(time.monotonic_ns(), pins_mv)
    cfg = ShimConfig(shared_path=str(shared.path), vref_mv=ads.vref_mv, clkin_hz=ads.clkin_hz,
                     sclk_hz=ads.spi_max_speed_hz, cs_line=ads.cs_line, reset_line=ads.reset_line,
                     analog=AnalogPathConfig(default=ChannelAnalog(noise_mv_rms=0.0),
                                             crosstalk=0.0))
    (tmp_path / "shim.json").write_text(cfg.model_dump_json())
    env = dict(os.environ, PYTHONPATH=f"{SHIM}{os.pathsep}{ROOT}",
               **{ENV_CONFIG: str(tmp_path / "shim.json")})
    out = subprocess.run([sys.executable, "-c", PROGRAM, str(VEHICLE)], env=env,
                         capture_output=True, text=True, timeout=60, check=True)
    got = json.loads(out.stdout)
    # (a DRDY wait that timed out is this machine's load, a preempted scan thread: the
    # program's timing is judged by the process runs, not here)
    assert got["samples"] >= 10
    ains = [ads.channels[c] for c in load_vehicle(VEHICLE).channels]
    assert got["values"] == pytest.approx([pins_mv[a] for a in ains], abs=0.01)
    reads = shared.reads()
    # each read out is of the input the multiplexer had selected for it
    for r in reads[-20:]:
        assert r["mv"] == pytest.approx(pins_mv[r["ain"]], abs=0.01)
    # the channels of one scan are at least the settling time t18 apart
    gaps_ns = np.diff(reads["t_ns"][-len(ains):])
    assert gaps_ns.min() >= T18_MS[ads.data_rate_sps] * 1e6
    shared.close(remove=True)
