"""The ADS1256 driver's DRDY wait leaves the interpreter to the program's other threads:
the scan thread polls DRDY in a loop while the motion loop must wake on time (found by
``--stimulus dac``, docs/hil-wiring.md: a busy poll that never yields holds the GIL until
the interpreter's switch interval forces it off, delaying every motion tick)."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from firmware_bridge.adc.ads1256 import Ads1256Adc
from firmware_bridge.config import load_vehicle
from tests.support.ads1256_model import Ads1256Model, FakeLineRequest, FakeSpiDev, Value

VEHICLE = load_vehicle("qolo")
CFG = VEHICLE.adc_driver.ads1256
assert CFG is not None
#: the interpreter's switch interval for the test (s): long, so a poll that never yields
#: would delay the other thread by about this much
SWITCH_S = 0.05
#: the other thread wakes every this long (s) and measures how late it got the interpreter
WAKE_S = 0.001
#: ... and must never be later than this (s), far below SWITCH_S
LATE_MAX_S = 0.02


@pytest.mark.wallclock(realtime=False)   # the other thread's lateness is wall-clock time
def test_drdy_wait_yields_to_other_threads() -> None:
    chip = Ads1256Model()
    chip.drdy_stuck_high = True                 # the wait polls until its timeout
    cfg = CFG.model_copy(update={"drdy_timeout_s": 0.3})
    adc = Ads1256Adc(cfg, VEHICLE.channels, FakeSpiDev(chip),
                     FakeLineRequest(chip, cfg.drdy_line, cfg.cs_line, cfg.reset_line),
                     Value.INACTIVE, Value.ACTIVE, time.monotonic_ns, lambda ns: None)
    late: list[float] = []
    done = threading.Event()

    def other() -> None:
        while not done.is_set():
            t = time.monotonic()
            time.sleep(WAKE_S)
            late.append(time.monotonic() - t - WAKE_S)

    old = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_S)
    th = threading.Thread(target=other)
    try:
        th.start()
        assert adc.wait_drdy() is False
    finally:
        done.set()
        th.join()
        sys.setswitchinterval(old)
    assert len(late) > 10
    assert max(late) < LATE_MAX_S
