"""The electrical chain's bench side without a program: the codes it writes (correction,
code range), the scans it rebuilds from the conversions, its stimulus watchdog, and the
refusals of pin faults and ``--stimulus`` where they cannot run (one line)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.adc.ads1256 import FULL_SCALE_CODE
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.dut.pins.chain import DacChain, scans, write_pins_csv
from hil.run.runner import RunOptions, run_scenario
from hil.scenario.load import load_scenario
from hil.sim.pins.config import Correction, DacConfig, StimulusParams
from tests.support.processes import run

ROOT = Path(__file__).resolve().parents[4]
VEHICLE = load_vehicle(ROOT / "scenarios/process/vehicles/qolo_process.yaml")
N = len(VEHICLE.channels)
#: DAC8568 on its internal reference: 5000 mV over 65536 codes
MV_PER_CODE = 5000.0 / 65536
NS = 1_000_000_000


@pytest.fixture
def chain() -> DacChain:
    c = DacChain(VEHICLE, StimulusParams(correction={"fsr2": Correction(gain=1.25,
                                                                         offset_mv=-10.0)}),
                 "test")
    yield c
    c.close()


def test_codes_undo_the_correction_and_stay_in_range(chain: DacChain) -> None:
    mv = np.array([1000.0, 1000.0, 6000.0, -5.0, 0.0, 0.0, 0.0])
    codes = chain.codes_of(mv)
    assert codes[0] == round(1000.0 / MV_PER_CODE)
    assert codes[1] == round((1000.0 + 10.0) / 1.25 / MV_PER_CODE)
    assert codes[2] == 65535 and codes[3] == 0


def test_bad_wiring_is_refused() -> None:
    params = StimulusParams(dac=DacConfig(wiring={0: 0, 1: 1}))
    with pytest.raises(ConfigError, match="stimulus.dac.wiring.*fsr3"):
        DacChain(VEHICLE, params, "test")


def _log(chain: DacChain, t_ns: int, ain: int, mv: float) -> None:
    code = round(mv / 5000.0 * FULL_SCALE_CODE)
    chain.shared.log_read(t_ns, ain, code, mv)


def test_scans_are_rebuilt_in_channel_order(chain: DacChain) -> None:
    t0 = time.monotonic_ns()
    chain.send(np.full(N, 500.0), t0)
    for k in range(2 * N + 3):                 # two scans, then a broken one
        _log(chain, t0 + (k + 1) * 1000, k % N if k < 2 * N else 0, 100.0 * (k % N))
    t, values = scans(chain.table(t0), N)
    assert len(t) == 2 and values.shape == (2, N)
    assert values[1] == pytest.approx([100.0 * k for k in range(N)], abs=1e-3)
    assert t[0] == pytest.approx(N * 1000 / NS)


def test_watchdog_trips_only_after_its_time(chain: DacChain) -> None:
    p = chain.params
    t0 = time.monotonic_ns()
    chain.send(np.full(N, 1000.0), t0)
    t0 = chain.sent[-1].t_mono_ns
    settle = round(p.settle_s * NS)
    good = chain.expected_mv(0, chain.sent[-1].codes[0])
    _log(chain, t0 + settle + 1, 0, good)
    assert chain.watchdog() is None
    bad = good + 2 * p.watchdog_tolerance_mv
    _log(chain, t0 + settle + 2, 0, bad)
    _log(chain, t0 + settle + 2 + round(p.watchdog_s * NS) - 10, 0, bad)
    assert chain.watchdog() is None          # not yet for watchdog_s
    _log(chain, t0 + settle + 2 + round(p.watchdog_s * NS), 0, bad)
    why = chain.watchdog()
    assert why is not None and "fsr1" in why


def test_pins_csv(chain: DacChain, tmp_path: Path) -> None:
    t0 = time.monotonic_ns()
    chain.send(np.full(N, 250.0), t0)
    _log(chain, chain.sent[-1].t_mono_ns + 5, 2, 251.0)
    path = write_pins_csv(chain.table(t0), chain.channels, tmp_path / "pins.csv")
    head, row = path.read_text().splitlines()
    assert head == "t_s,channel,scripted_mv,dac_code,pin_mv,read_mv"
    assert row.split(",")[1:4] == ["fsr3", "250.0000", str(round(250.0 / MV_PER_CODE)) + ".0000"]


def test_pin_faults_refused_in_process(tmp_path: Path) -> None:
    scn = load_scenario(ROOT / "scenarios/pins/pin_open.yaml")
    with pytest.raises(ConfigError, match="pin_open only with hil run --dut process --stimulus dac"):
        run_scenario(scn, tmp_path, RunOptions())


def test_stimulus_needs_process_mode() -> None:
    import sys

    r = run([sys.executable, "-m", "hil.cli.main", "run", "--stimulus", "dac",
             str(ROOT / "scenarios/process/forward.yaml")], 60, cwd=ROOT, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--stimulus" in r.stderr


def test_pin_faults_need_the_dac_stimulus() -> None:
    import sys

    r = run([sys.executable, "-m", "hil.cli.main", "run", "--dut", "process",
             str(ROOT / "scenarios/pins/pin_short_ground.yaml")], 60, cwd=ROOT, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--stimulus dac only" in r.stderr
