"""The stimulus: sample times, holds, ramps, raw overrides, thumbs, replay,
sensor faults, determinism, speed, and Algorithm 1's sweep recordings."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.calibration import calibrate
from firmware_bridge.intent import IntentParams, intent_batch
from hil.riders.contact import posture_cop
from hil.scenario.load import load_scenario
from hil.scenario.schema import Scenario
from hil.scenario.stimulus import (
    SWEEP_POSTURES,
    Stimulus,
    build_stimulus,
    sample_times_ns,
    sweep_recordings,
)

RATE = 150  # qolo intent.rate_hz, restated
NOMINAL_BETA = (-0.6, -0.2, 0.2, 0.6)  # qolo_nominal.yaml, restated
P_MAX = 3000.0
FULL_THUMB = 4000.0  # qolo safety.thumb_full_press
CLEAN = {"like": "nominal", "name": "clean", "noise_std_adc": 0.0, "baseline_adc": 0.0,
         "gain": 1.0, "curvature": 0.0, "asymmetry": 0.0}  # intent gives back what was asked
CLEAN_RIDER = "rider: {" + ", ".join(f"{k}: {v}" for k, v in CLEAN.items()) + "}\n"
NOISY_RIDER = "rider: p4\n"
HEAD = "description: stimulus test\nvehicle: qolo\n"


def _load(tmp_path: Path, body: str, duration_s: float = 10.0, rider: str = CLEAN_RIDER,
          name: str = "scn.yaml") -> Scenario:
    path = tmp_path / name
    path.write_text(HEAD + f"duration_s: {duration_s}\n" + rider + body, encoding="utf-8")
    return load_scenario(path)


def _build(scn: Scenario, seed: int = 0) -> Stimulus:
    res = scn.resolved
    assert res.profile is not None
    return build_stimulus(scn, res.vehicle, res.profile, np.random.default_rng(seed))


def _at(stim: Stimulus, t_s: float) -> int:
    """Index of the first sample at or after t_s."""
    return int(np.searchsorted(stim.t_ns, round(t_s * 1e9)))


def _intent(scn: Scenario, stim: Stimulus):  # type: ignore[no-untyped-def]
    res = scn.resolved
    assert res.profile is not None
    return intent_batch(stim.values, IntentParams.from_config(res.vehicle, res.profile))


def test_sample_times_are_integer_deadlines() -> None:
    t = sample_times_ns(10.0, RATE)
    assert t.dtype == np.int64 and len(t) == 1500
    k = np.arange(1500)
    assert (t == (k * 1_000_000_000) // RATE).all()
    assert len(sample_times_ns(600.0, RATE)) == 90_000
    assert t[-1] < 10_000_000_000


def test_posture_table() -> None:
    b = NOMINAL_BETA
    assert posture_cop("forward", b) == pytest.approx(0.0)
    assert posture_cop("turn_left", b) == pytest.approx(0.4)
    assert posture_cop("turn_right", b) == pytest.approx(-0.4)
    assert posture_cop("spin_left", b) == pytest.approx(0.8)
    assert posture_cop("spin_right", b) == pytest.approx(-0.8)
    assert posture_cop("neutral", b) == 0.0


def test_holds_and_default_pressures(tmp_path: Path) -> None:
    scn = _load(tmp_path, "input:\n  - {t_s: 1, posture: forward}\n"
                "  - {t_s: 4, posture: spin_left, pressure: 0.9}\n  - {t_s: 7, posture: neutral}\n")
    stim = _build(scn)
    assert stim.values.shape == (1500, 7) and stim.channels[0] == "fsr1"
    assert (stim.pressure[: _at(stim, 1)] == 0).all()
    fwd = slice(_at(stim, 1), _at(stim, 4))
    assert (stim.pressure[fwd] == 0.6).all() and np.allclose(stim.cop[fwd], 0.0)
    spin = slice(_at(stim, 4), _at(stim, 7))
    assert (stim.pressure[spin] == 0.9).all() and np.allclose(stim.cop[spin], 0.8)
    assert (stim.pressure[_at(stim, 7):] == 0).all()
    # the clean rider reproduces what was asked through the intent law
    out = _intent(scn, stim)
    assert np.allclose(out.pressure[fwd], 0.6 * P_MAX, rtol=1e-4)
    assert np.allclose(out.cop[spin], 0.8, atol=1e-3)
    assert (out.v_mps[fwd] > 0).all() and (out.omega_radps[spin] > 0).all()
    assert not out.active[: _at(stim, 1)].any() and not out.active[_at(stim, 7):].any()


def test_ramps_are_linear(tmp_path: Path) -> None:
    scn = _load(tmp_path, "input:\n  - {t_s: 1, posture: forward, ramp_s: 2}\n"
                "  - {t_s: 5, cop: 0.5, pressure: 0.2, ramp_s: 1}\n")
    stim = _build(scn)
    t = stim.t_ns / 1e9
    up = (t >= 1) & (t < 3)
    assert np.allclose(stim.pressure[up], 0.6 * (t[up] - 1) / 2)
    assert np.allclose(stim.cop[up], 0.0)  # from zero pressure only the pressure ramps
    assert np.allclose(stim.pressure[(t >= 3) & (t < 5)], 0.6)
    blend = (t >= 5) & (t < 6)
    u = t[blend] - 5
    assert np.allclose(stim.cop[blend], 0.5 * u)
    assert np.allclose(stim.pressure[blend], 0.6 + (0.2 - 0.6) * u)
    assert np.allclose(stim.cop[t >= 6], 0.5) and np.allclose(stim.pressure[t >= 6], 0.2)
    assert np.all(np.diff(stim.pressure[up]) > 0)


def test_ramp_to_neutral_keeps_the_cop(tmp_path: Path) -> None:
    scn = _load(tmp_path, "input:\n  - {t_s: 0, posture: turn_left}\n"
                "  - {t_s: 5, posture: neutral, ramp_s: 1}\n")
    stim = _build(scn)
    down = slice(_at(stim, 5), _at(stim, 6))
    assert np.allclose(stim.cop[down], 0.4) and np.all(np.diff(stim.pressure[down]) < 0)
    assert (stim.pressure[_at(stim, 6):] == 0).all()


def test_raw_channels_override_only_their_span(tmp_path: Path) -> None:
    body = "input:\n  - {t_s: 0, posture: forward}\n  - {t_s: 3, posture: forward%s}\n" \
           "  - {t_s: 6, posture: neutral}\n"
    plain = _build(_load(tmp_path, body % "", rider=NOISY_RIDER, name="a.yaml"), seed=4)
    over = _build(_load(tmp_path, body % ", channels: {fsr3: 1234.5, thumb_left: 0}",
                        rider=NOISY_RIDER, name="b.yaml"), seed=4)
    span = slice(_at(plain, 3), _at(plain, 6))
    assert (over.values[span, 2] == 1234.5).all() and (over.values[span, 5] == 0).all()
    mask = np.ones(plain.values.shape, dtype=bool)
    mask[span, 2] = mask[span, 5] = False
    assert np.array_equal(over.values[mask], plain.values[mask])


def test_channels_only_segment_is_neutral_plus_override(tmp_path: Path) -> None:
    scn = _load(tmp_path, "input:\n  - {t_s: 2, channels: {fsr1: 4000.0}}\n")
    stim = _build(scn)
    after = slice(_at(stim, 2), None)
    assert (stim.pressure[after] == 0).all()
    assert (stim.values[after, 0] == 4000.0).all() and (stim.values[after, 1:5] == 0).all()


def test_thumbs(tmp_path: Path) -> None:
    scn = _load(tmp_path, "thumbs:\n  - {t_s: 2, until_s: 4, left: 1.0}\n"
                "  - {t_s: 5, until_s: 6, left: 0.5, right: 0.25}\n")
    stim = _build(scn)
    t = stim.t_ns / 1e9
    assert (stim.thumb_left[(t >= 2) & (t < 4)] == 1.0).all()
    assert (stim.thumb_left[(t < 2) | ((t >= 4) & (t < 5)) | (t >= 6)] == 0).all()
    second = (t >= 5) & (t < 6)
    assert np.allclose(stim.values[second, 5], 0.5 * FULL_THUMB, atol=1e-3)
    assert np.allclose(stim.values[second, 6], 0.25 * FULL_THUMB, atol=1e-3)


FAULTS = "faults:\n  - {t_s: 2, until_s: 3, kind: %s}\n"
FORWARD = "input:\n  - {t_s: 0, posture: forward}\n"


@pytest.mark.parametrize("fault", ["sensor_stuck, channel: fsr2", "sensor_nan, channel: fsr2",
                                   "sensor_out_of_range, channel: fsr2, value: 6000",
                                   "sensor_out_of_range, channel: fsr2", "sensor_stale",
                                   "drive_silent, side: left", "can_send_failure"])
def test_sensor_fault_effects(tmp_path: Path, fault: str) -> None:
    clean = _build(_load(tmp_path, FORWARD, rider=NOISY_RIDER, name="a.yaml"), seed=2)
    hurt = _build(_load(tmp_path, FORWARD + FAULTS % fault, rider=NOISY_RIDER, name="b.yaml"),
                  seed=2)
    win = slice(_at(clean, 2), _at(clean, 3))
    outside = np.ones(len(clean), dtype=bool)
    outside[win] = False
    kind = fault.split(",")[0]
    if kind == "sensor_stale":
        assert hurt.frozen[win].all() and not hurt.frozen[outside].any()
        assert np.array_equal(hurt.values, clean.values)
        return
    assert not hurt.frozen.any()
    assert np.array_equal(hurt.values[outside], clean.values[outside])
    others = [0, 2, 3, 4, 5, 6]
    assert np.array_equal(hurt.values[win][:, others], clean.values[win][:, others])
    col = hurt.values[win, 1]
    if kind == "sensor_stuck":
        assert (col == clean.values[win.start, 1]).all() and np.ptp(clean.values[win, 1]) > 0
    elif kind == "sensor_nan":
        assert np.isnan(col).all()
    elif kind == "sensor_out_of_range":
        assert (col == (6000.0 if "6000" in fault else 5500.0)).all()
    else:  # drive and link faults do not touch the ADC
        assert np.array_equal(col, clean.values[win, 1])


def test_open_ended_fault_lasts_to_the_end(tmp_path: Path) -> None:
    stim = _build(_load(tmp_path, FORWARD + "faults:\n  - {t_s: 8, kind: sensor_nan, "
                        "channel: fsr5}\n"))
    assert np.isnan(stim.values[_at(stim, 8):, 4]).all()
    assert not np.isnan(stim.values[: _at(stim, 8)]).any()


def test_deterministic_for_a_seed(tmp_path: Path) -> None:
    scn = _load(tmp_path, FORWARD + "  - {t_s: 3, posture: spin_right, ramp_s: 1}\n",
                rider=NOISY_RIDER)
    a, b, c = _build(scn, seed=7), _build(scn, seed=7), _build(scn, seed=8)
    for name in ("t_ns", "values", "frozen", "cop", "pressure", "thumb_left"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.values, c.values)


def test_replay_holds_last(tmp_path: Path) -> None:
    rows = ["t_s,fsr1,fsr2,fsr3,fsr4,fsr5,thumb_left,thumb_right"]
    rows += [f"{10 + 0.5 * i},{100 * i},0,0,0,0,0,0" for i in range(4)]  # starts at 10 s
    (tmp_path / "rec.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    scn = _load(tmp_path, "replay: rec.csv\nfaults:\n  - {t_s: 2.5, kind: sensor_nan, "
                "channel: fsr2}\n", duration_s=3.0)
    stim = _build(scn)
    t = stim.t_ns / 1e9
    expect = np.minimum(np.floor(t / 0.5 + 1e-9), 3) * 100
    assert np.array_equal(stim.values[:, 0], expect)
    assert np.isnan(stim.cop).all() and np.isnan(stim.values[t >= 2.5, 1]).all()


def test_adc_serves_the_samples(tmp_path: Path) -> None:
    stim = _build(_load(tmp_path, FORWARD))
    adc = stim.adc()
    sample = adc.read(int(stim.t_ns[10]) + 1)
    assert sample is not None and sample.t_ns == stim.t_ns[10]
    assert sample.values == tuple(stim.values[10])


def test_ten_minutes_build_fast(tmp_path: Path) -> None:
    segs = "".join(f"  - {{t_s: {10 * i}, posture: {p}, ramp_s: 1}}\n" for i, p in
                   enumerate(["forward", "turn_left", "spin_right", "neutral"] * 15))
    scn = _load(tmp_path, "input:\n" + segs + "faults:\n  - {t_s: 5, until_s: 8, "
                "kind: sensor_stuck, channel: fsr1}\n", duration_s=600, rider=NOISY_RIDER)
    _build(scn)
    best = np.inf
    for _ in range(3):   # CPU time of this process: what the build costs, however loaded
        t0 = time.process_time()   # the machine is (another test beside it waits for its
        stim = _build(scn)         # CPU in wall-clock time, not here)
        best = min(best, time.process_time() - t0)
    assert len(stim) == 90_000
    assert best < 0.25, f"10-minute stimulus took {best * 1e3:.0f} ms of CPU"


def test_sweep_recordings(tmp_path: Path) -> None:
    scn = _load(tmp_path, "")
    res = scn.resolved
    assert res.profile is not None
    neutral, sweep = sweep_recordings(res.vehicle, res.profile, CLEAN,
                                      np.random.default_rng(0), 3.0, 4.0)
    assert neutral.values.shape == (3 * RATE, 7) and sweep.values.shape == (40 * RATE, 7)
    assert neutral.t_s[0] == 0 and sweep.t_s[0] == 0 and neutral.channels == tuple(res.vehicle.channels)
    assert (neutral.values == 0).all()
    out = intent_batch(sweep.values, IntentParams.from_config(res.vehicle, res.profile))
    per = 4 * RATE
    cops = [float(np.mean(out.cop[k * per:(k + 1) * per])) for k in range(10)]
    want = [posture_cop(p, NOMINAL_BETA) for p in SWEEP_POSTURES]
    assert np.allclose(cops, want, atol=1e-3)
    assert SWEEP_POSTURES[:5] == SWEEP_POSTURES[5:][::-1]
    assert np.allclose(out.pressure, P_MAX, rtol=1e-4)  # maximum press throughout


def test_sweep_calibrates_a_rider(tmp_path: Path) -> None:
    scn = _load(tmp_path, "")
    res = scn.resolved
    assert res.profile is not None
    neutral, sweep = sweep_recordings(res.vehicle, res.profile, "p4",
                                      np.random.default_rng(1), 5.0, 5.0)
    prof = calibrate(res.vehicle, neutral, sweep, rider="p4", created="t", sources={})
    assert all(a > 0 for a in prof.alpha)
    assert list(prof.beta) == sorted(prof.beta)
