"""``cycle.jitter`` judged from the bus (hil/checks/observed_cycle.py): synthetic receive times of
a scheduler's ticks (exact grid, any phase, clock drift, delays, skipped ticks, idle gaps)
give back the delays; a delay past the bound or a loop at the wrong rate fails."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from hil.checks.observed_cycle import observed_cycle_check, program_summary, tick_lateness_ns
from hil.record.signals import BASE_COLUMNS, Signals

ROOT = Path(__file__).resolve().parents[3]
VEHICLE = load_vehicle(ROOT / "scenarios" / "process" / "vehicles" / "qolo_process.yaml")
T_NS = 2_000_000             # 500 Hz, restated
BOUND_NS = 500_000 + 500_000  # the bench defaults jitter_bound_ns + observation.send_spread_ns, restated


def _ticks(n: int, phase_s: float, drift_ppm: float, delays_ns: np.ndarray,
           skip: np.ndarray, start_s: float = 100.0) -> np.ndarray:
    k = np.arange(n)[~skip]
    return start_s + phase_s + k * (T_NS / 1e9) * (1 + drift_ppm * 1e-6) + delays_ns[~skip] / 1e9


def _signals(t: np.ndarray) -> Signals:
    cols = {c: np.zeros(t.size) for c in BASE_COLUMNS}
    cols.update(t_s=t - t[0], cmd_frames_left=np.ones(t.size), cmd_frames_right=np.ones(t.size))
    return Signals(columns=cols, adc_channels=())


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.002, exclude_max=True),
       st.floats(-50.0, 50.0), st.integers(0, 400_000))
def test_the_lateness_is_the_delay_behind_the_grid(seed: int, phase_s: float, drift: float,
                                                   spread_ns: int) -> None:
    rng = np.random.default_rng(seed)
    n = 1500
    delays = rng.uniform(0, spread_ns, n)
    delays[rng.choice(n, 50, replace=False)] = 0.0        # some ticks seen at no delay
    skip = np.zeros(n, dtype=bool)
    skip[rng.choice(np.arange(1, n - 1), 10, replace=False)] = True
    t = _ticks(n, phase_s, drift, delays, skip)
    late, k = tick_lateness_ns(t, T_NS)
    kept = delays[~skip]
    # each tick's lateness is its delay, to the envelope's error (drift, the percentile)
    assert np.abs(late - kept).max() <= 40_000 + 0.02 * spread_ns
    assert int((np.diff(k) - 1).sum()) == int(skip.sum())   # skipped ticks are counted
    res = observed_cycle_check(_signals(t), VEHICLE)
    assert res.passed == (res.value <= BOUND_NS)
    assert res.passed and f"{int(skip.sum())} ticks not seen" in res.detail


def test_late_ticks_and_a_wrong_rate_fail() -> None:
    rng = np.random.default_rng(3)
    n = 1500
    skip = np.zeros(n, dtype=bool)
    delays = rng.uniform(0, 100_000, n)
    delays[rng.choice(n, 30, replace=False)] = 1_300_000   # 2 % of the ticks 1.3 ms late
    res = observed_cycle_check(_signals(_ticks(n, 0.0007, 5.0, delays, skip)), VEHICLE)
    assert not res.passed and res.value > BOUND_NS and res.bound == BOUND_NS
    half = np.arange(n) % 2 == 1                             # every second tick missing: 250 Hz
    res = observed_cycle_check(_signals(_ticks(n, 0.0007, 0.0, np.zeros(n), half)), VEHICLE)
    assert not res.passed and "wrong rate" in res.detail
    few = observed_cycle_check(_signals(np.array([1.0])), VEHICLE)
    assert not few.passed


def test_an_idle_gap_is_not_skipped_ticks(tmp_path: Path) -> None:
    n = 1000
    skip = np.zeros(n, dtype=bool)
    skip[300:700] = True          # no commands for 0.8 s: drives IDLE after a stop
    t = _ticks(n, 0.0011, 0.0, np.full(n, 50_000.0), skip)
    log = tmp_path / "controller.log"
    log.write_text("not json\n" + json.dumps({"event": "summary", "motion_jitter_p99_ns": 1.2e5,
                                              "overruns": 3}) + "\n")
    res = observed_cycle_check(_signals(t), VEHICLE, log)
    assert res.passed and "0 ticks not seen" in res.detail
    assert "the program's own log: jitter p99 120 us, 3 overruns" in res.detail
    assert program_summary(tmp_path / "missing.log") is None


def test_no_commanded_tick_is_not_run_only_when_no_state_commands_the_drives() -> None:
    from firmware_bridge.states import ControllerState as State
    # status rows only (0 command frames): the drives never came up, the controller is in
    # BOOT, then FAULT (a CiA 402 start-up failure: no PDO goes to an unstarted drive)
    t = np.arange(0.0, 1.0, 0.02)
    cols = {c: np.zeros(t.size) for c in BASE_COLUMNS}
    state = np.where(t < 0.1, int(State.BOOT), int(State.FAULT)).astype(float)
    cols.update(t_s=t, state=state)
    res = observed_cycle_check(Signals(columns=cols, adc_channels=()), VEHICLE)
    assert res.verdict == "not_run" and "never in a state that commands" in res.detail
    # the same silence while READY (it should command its drives every tick): a failure
    cols["state"] = np.full(t.size, float(State.READY))
    res = observed_cycle_check(Signals(columns=cols, adc_channels=()), VEHICLE)
    assert res.verdict == "fail" and "0 motion ticks" in res.detail
