"""``--stimulus dac``: the bench's DAC update of 8 channels against the ADC's sample period.

``python -m bench.dac_bench [--updates N] [--vehicle FILE] [--bench-config FILE]
[--json out.json]`` prints a table. Benchmark, not a test: nothing asserts.

Method. The bench's DAC driver (:class:`hil.dut.pins.dac.DacDriver`) writes ``--updates``
updates of all 8 channels (changing codes) to the DAC8568 model, timed on
``perf_counter_ns`` per update: the Python cost of building and sending the 8 frames
(the model's own work included, an upper bound of what spidev costs). Beside it: the
SPI time the chip needs for the 8 frames at the configured clock (8 × 32 bits /
``stimulus.dac.spi_max_speed_hz``), the ADS1256's sample period at the vehicle's scan
rate (``1 / intent.rate_hz``: the program's scan of all channels) and one conversion at
its data rate (``1 / adc_driver.ads1256.data_rate_sps``); the ratios say how much of
each the update takes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from firmware_bridge.config import load_vehicle
from hil.checks.bench import load_bench_params
from hil.dut.pins.dac import DacDriver
from hil.sim.pins.config import DAC_CHANNELS, DAC_CODES
from hil.sim.pins.dac8568 import FRAME_BYTES, Dac8568Model

DEFAULT_UPDATES = 20_000
DEFAULT_VEHICLE = "scenarios/process/vehicles/qolo_process.yaml"
NS_PER_S = 1_000_000_000
BITS_PER_BYTE = 8


def measure(updates: int, vehicle_path: str, bench_config: Path | None) -> dict[str, float]:
    """The figures (module docstring), ns unless named otherwise."""
    vehicle = load_vehicle(vehicle_path)
    dac_cfg = load_bench_params(bench_config).stimulus.dac
    ads = vehicle.adc_driver.ads1256
    drv = DacDriver(dac_cfg, Dac8568Model())
    drv.setup()
    rng = np.random.default_rng(0)
    codes = rng.integers(0, DAC_CODES, size=(updates, DAC_CHANNELS)).tolist()
    cost = np.empty(updates, dtype=np.int64)
    for k, row in enumerate(codes):
        t0 = time.perf_counter_ns()
        drv.write_codes(row)
        cost[k] = time.perf_counter_ns() - t0
    spi_ns = DAC_CHANNELS * FRAME_BYTES * BITS_PER_BYTE * NS_PER_S / dac_cfg.spi_max_speed_hz
    scan_ns = NS_PER_S / vehicle.intent.rate_hz
    conv_ns = NS_PER_S / ads.data_rate_sps if ads is not None else float("nan")
    p50, p99 = (float(np.percentile(cost, q)) for q in (50, 99))
    return {"updates": float(updates), "update_p50_ns": p50, "update_p99_ns": p99,
            "update_max_ns": float(cost.max()), "spi_wire_ns": spi_ns,
            "adc_sample_period_ns": scan_ns, "adc_conversion_ns": conv_ns,
            "p99_share_of_sample_period": p99 / scan_ns,
            "spi_share_of_sample_period": spi_ns / scan_ns}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=DEFAULT_UPDATES)
    ap.add_argument("--vehicle", default=DEFAULT_VEHICLE)
    ap.add_argument("--bench-config", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    r = measure(args.updates, args.vehicle, args.bench_config)
    us = 1e-3
    print(f"DAC update of {DAC_CHANNELS} channels, {int(r['updates'])} updates")
    print(f"  Python (driver + model)  p50 {r['update_p50_ns'] * us:8.1f} us   "
          f"p99 {r['update_p99_ns'] * us:8.1f} us   max {r['update_max_ns'] * us:8.1f} us")
    print(f"  SPI on the wire          {r['spi_wire_ns'] * us:8.1f} us")
    print(f"  ADC sample period        {r['adc_sample_period_ns'] * us:8.1f} us   "
          f"(p99 update = {100 * r['p99_share_of_sample_period']:.1f} %, wire = "
          f"{100 * r['spi_share_of_sample_period']:.2f} %)")
    print(f"  one ADC conversion       {r['adc_conversion_ns'] * us:8.1f} us")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
