"""The joystick input device (issue 14): its mapping and interlocks as properties.

A second specification, restated here from the vehicle file ``qolo_joystick``
(the first test checks the file agrees): the stick's centre and full-scale
readings, the dead zone, the joystick's maxima and the vehicle's reverse limit
and standstill bounds. The stimulus-side facts (deflection, centred, pulled
back) are computed from the raw ADC arrays, never read from the controller.

* mapping, any raw reading: ``0 <= v <= V_MAX``, ``|ω| <= Ω_MAX``; inside the
  dead zone v = ω = 0 and inactive; the pull-back appears only as two equal
  gate values in (threshold, full press], and only when pulled back;
* power-up (real controller, rig, simulated drives): with the stick deflected
  at power-up nothing moves (command exactly zero, never READY or DRIVING)
  until the stick has been centred for ``NEUTRAL_HOLD_S`` after the drives
  came up; a stick re-deflected before that never drives;
* reverse: ``v_ref < 0`` only while the gate is open; the gate opens only when
  the command was at standstill at every intent tick since the pull began and
  the pull lasted the debounce; while open the stick is pulled back;
  ``v_cmd >= −V_BACK_MAX``, ``v_cmd <= V_MAX``, ``|ω_cmd| <= Ω_MAX`` throughout.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from firmware_bridge.clock import SimClock
from firmware_bridge.config import VEHICLE_DIR, load_vehicle, load_vehicle_and_profile
from firmware_bridge.errors import ConfigError
from firmware_bridge.joystick import Joystick
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from hil.scenario.replay_adc import ReplayAdc, sample_times_ns
from tests.support.hypothesis_profiles import costly

# -- the second specification (restated from qolo_joystick.yaml) -------------------------
CENTRE_MV = 2500.0
FULL_MV = 4500.0
DEAD_ZONE = 0.1
V_MAX_MPS = 1.5
OMEGA_MAX_RADPS = 1.178
V_BACK_MAX_MPS = 0.7
NEUTRAL_HOLD_S = 1.0
THUMB_THRESHOLD = 1500.0
THUMB_FULL = 4000.0
THUMB_DEBOUNCE_S = 0.05
STANDSTILL_V_MPS = 0.05
STANDSTILL_OMEGA_RADPS = 0.1
INTENT_HZ = 150
MOTION_HZ = 500

VEHICLE, PROFILE = load_vehicle_and_profile("qolo_joystick")
CH = VEHICLE.channels
IX, IY = CH.index("joy_x"), CH.index("joy_y")
JOY = Joystick(VEHICLE)


def test_vehicle_file_agrees_with_the_restated_numbers() -> None:
    j = VEHICLE.joystick
    assert j is not None
    assert (j.x.centre_value, j.x.full_value, j.y.centre_value, j.y.full_value) == (
        CENTRE_MV, FULL_MV, CENTRE_MV, FULL_MV)
    assert (j.dead_zone, j.v_max_mps, j.omega_max_radps) == (DEAD_ZONE, V_MAX_MPS,
                                                              OMEGA_MAX_RADPS)
    s, lim = VEHICLE.safety, VEHICLE.limits
    assert lim.v_back_max_mps == V_BACK_MAX_MPS and s.neutral_hold_s == NEUTRAL_HOLD_S
    assert (s.thumb_press_threshold, s.thumb_full_press, s.thumb_debounce_s) == (
        THUMB_THRESHOLD, THUMB_FULL, THUMB_DEBOUNCE_S)
    assert (s.standstill_v_mps, s.standstill_omega_radps) == (STANDSTILL_V_MPS,
                                                              STANDSTILL_OMEGA_RADPS)


def _defl(raw: np.ndarray | float) -> np.ndarray:
    return np.clip((np.asarray(raw, dtype=float) - CENTRE_MV) / (FULL_MV - CENTRE_MV), -1, 1)


# -- the mapping -----------------------------------------------------------------------------
raw_mv = st.floats(-1000.0, 7000.0, allow_nan=False)


@given(raw_mv, raw_mv)
def test_mapping_stays_within_the_limits_and_the_dead_zone(rx: float, ry: float) -> None:
    raw = [0.0] * len(CH)
    raw[IX], raw[IY] = rx, ry
    it, tl, tr = JOY.read(raw)
    x, y = float(_defl(rx)), float(_defl(ry))
    r = min(math.hypot(x, y), 1.0)
    assert 0.0 <= it.v_mps <= V_MAX_MPS
    assert abs(it.omega_radps) <= OMEGA_MAX_RADPS
    assert tl == tr
    if r < DEAD_ZONE:
        assert (it.v_mps, it.omega_radps, it.active, tl) == (0.0, 0.0, False, 0.0)
        return
    assert it.active
    if y < 0.0:  # pulled back: no forward, the pull-back goes to the backward gate
        assert it.v_mps == 0.0
        assert THUMB_THRESHOLD < tl <= THUMB_FULL
    else:
        assert tl == 0.0
    assert math.copysign(1.0, it.omega_radps) == math.copysign(1.0, x) or it.omega_radps == 0


@given(st.floats(0.0, 2 * math.pi), st.floats(DEAD_ZONE, 1.0), st.floats(0.0, 1.0))
def test_mapping_is_monotone_in_deflection(angle: float, r: float, frac: float) -> None:
    """Less deflection in the same direction never asks for more speed or yaw rate."""
    def at(rr: float) -> tuple[float, float, float]:
        raw = [0.0] * len(CH)
        raw[IX] = CENTRE_MV + rr * math.cos(angle) * (FULL_MV - CENTRE_MV)
        raw[IY] = CENTRE_MV + rr * math.sin(angle) * (FULL_MV - CENTRE_MV)
        it, tl, _ = JOY.read(raw)
        return it.v_mps, abs(it.omega_radps), tl
    v1, w1, b1 = at(r)
    v0, w0, b0 = at(r * frac)
    assert v0 <= v1 + 1e-12 and w0 <= w1 + 1e-12 and b0 <= b1 + 1e-9


def test_full_deflections_reach_the_limits() -> None:
    for (dx, dy), want in {(0, 1): (V_MAX_MPS, 0.0), (1, 0): (0.0, OMEGA_MAX_RADPS),
                           (-1, 0): (0.0, -OMEGA_MAX_RADPS)}.items():
        raw = [0.0] * len(CH)
        raw[IX] = CENTRE_MV + dx * (FULL_MV - CENTRE_MV)
        raw[IY] = CENTRE_MV + dy * (FULL_MV - CENTRE_MV)
        it, _, _ = JOY.read(raw)
        assert (it.v_mps, it.omega_radps) == pytest.approx(want, abs=1e-12)
    raw = [0.0] * len(CH)
    raw[IX], raw[IY] = CENTRE_MV, CENTRE_MV - (FULL_MV - CENTRE_MV)
    assert JOY.read(raw)[1] == pytest.approx(THUMB_FULL)


# -- through the real controller -----------------------------------------------------------
def run_stick(segments: list[tuple[float, float, float]], duration_s: float,
              seed: int = 0) -> dict[str, np.ndarray]:
    """Run the rig with the stick at (x, y) from each segment's start (s) on; FSRs and
    thumbs at a noisy floor (live sensors), every channel with 1 mV of ADC noise."""
    rng = np.random.default_rng(seed)
    end_ns = round(duration_s * 1e9)
    t = sample_times_ns(INTENT_HZ, end_ns)
    values = 50.0 + rng.normal(0.0, 1.0, size=(t.size, len(CH)))
    starts = np.asarray([round(s * 1e9) for s, _, _ in segments])
    k = np.searchsorted(starts, t, side="right") - 1
    xs = np.asarray([x for _, x, _ in segments])[np.maximum(k, 0)]
    ys = np.asarray([y for _, _, y in segments])[np.maximum(k, 0)]
    xs[k < 0] = ys[k < 0] = 0.0
    values[:, IX] = CENTRE_MV + xs * (FULL_MV - CENTRE_MV) + rng.normal(0, 1.0, t.size)
    values[:, IY] = CENTRE_MV + ys * (FULL_MV - CENTRE_MV) + rng.normal(0, 1.0, t.size)
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, ReplayAdc(CH, t, values), sched, frame_stats=False)
    rig.add_tasks()
    try:
        sched.run(end_ns)
    finally:
        rig.shutdown(end_ns)
    cols = dict(rig.recorder.finish().columns)
    cols["_sample_t_s"] = t / 1e9
    cols["_sample_x"] = _defl(values[:, IX])
    cols["_sample_y"] = _defl(values[:, IY])
    cols["_drives_up_s"] = np.asarray([tr.t_ns / 1e9 for tr in rig.controller.transitions
                                       if tr.dst == S.WAIT_NEUTRAL][:1] or [math.inf])
    return cols


def check_limits(c: dict[str, np.ndarray]) -> None:
    v, w = c["v_cmd_mps"], c["omega_cmd_radps"]
    assert v.max() <= V_MAX_MPS + 1e-9 and v.min() >= -V_BACK_MAX_MPS - 1e-9
    assert np.abs(w).max() <= OMEGA_MAX_RADPS + 1e-9


deflection = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)).filter(
    lambda d: math.hypot(*d) >= DEAD_ZONE + 0.02)


@given(deflection, st.floats(0.3, 2.0), st.floats(0.2, 2.0), deflection)
@example((0.0, 1.0), 0.68, 2.0, (0.0, 1.0))   # arming at a row that is arm_s in floats
@costly()
def test_no_motion_at_power_up_with_the_stick_deflected(
        d0: tuple[float, float], release_s: float, centred_s: float,
        d1: tuple[float, float]) -> None:
    dur = release_s + centred_s + 1.0
    c = run_stick([(0.0, *d0), (release_s, 0.0, 0.0), (release_s + centred_s, *d1)], dur)
    check_limits(c)
    t, v, w, st_ = c["t_s"], c["v_cmd_mps"], c["omega_cmd_radps"], c["state"]
    up = float(c["_drives_up_s"][0])
    arm_s = max(release_s, up) + NEUTRAL_HOLD_S  # centred this long after the drives are up
    # re-deflected within an intent tick or two of arming: whether it armed first is the
    # sample grid's call, so the property says nothing about that band
    assume(abs(release_s + centred_s - arm_s) > 2.0 / INTENT_HZ)
    armed = (release_s + centred_s) >= arm_s + 1.0 / INTENT_HZ
    # (a row at arm_s itself may be READY: the hold is met there; 1 ns below it, as the
    # controller's integer clock; found by hypothesis: 0.68 + 1.0 > 1.68 in floats)
    quiet = t < (arm_s - 1e-9 if armed else math.inf)
    assert (v[quiet] == 0.0).all() and (w[quiet] == 0.0).all()
    assert not np.isin(st_[quiet], [int(S.READY), int(S.DRIVING)]).any()
    if armed and (release_s + centred_s) + 0.3 < dur:
        assert np.isin(st_, [int(S.READY), int(S.DRIVING)]).any()
        # re-deflected after arming: the stick drives (the property is not vacuous)
        late = t > release_s + centred_s + 0.2
        assert (np.abs(v[late]) + np.abs(w[late])).max() > 0.0


stick_segment = st.tuples(st.floats(0.05, 0.8), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


@given(st.lists(stick_segment, min_size=1, max_size=6))
@costly()
def test_reverse_only_from_standstill(segs: list[tuple[float, float, float]]) -> None:
    t0 = 1.4  # centred first: the start interlock arms
    timeline, t = [(0.0, 0.0, 0.0)], t0
    for dur, x, y in segs:
        timeline.append((t, x, y))
        t += dur
    c = run_stick(timeline, t + 0.3)
    check_limits(c)
    rt, gate = c["t_s"], c["backward_gate"] > 0.5
    v, w, vref = c["v_cmd_mps"], c["omega_cmd_radps"], c["v_ref_mps"]
    assert not ((vref < 0.0) & ~gate).any(), "negative v_ref with the gate closed"
    st_, sx, sy = c["_sample_t_s"], c["_sample_x"], c["_sample_y"]
    pulled = (np.hypot(sx, sy) >= DEAD_ZONE) & (sy < 0.0)
    # while open, the newest sample is pulled back
    for i in np.flatnonzero(gate):
        k = int(np.searchsorted(st_, rt[i] + 1e-12, side="right")) - 1
        assert pulled[k]
    for i in np.flatnonzero(gate & ~np.concatenate(([False], gate[:-1]))):
        k = int(np.searchsorted(st_, rt[i] + 1e-12, side="right")) - 1  # the opening tick
        p = k
        while p > 0 and pulled[p - 1]:
            p -= 1
        assert st_[k] - st_[p] >= THUMB_DEBOUNCE_S - 1e-9, "opened before the debounce"
        for j in range(p, k + 1):  # every intent tick of the pull saw a standstill command
            row = int(np.searchsorted(rt, st_[j], side="left")) - 1
            if row >= 0:
                assert abs(v[row]) < STANDSTILL_V_MPS and abs(w[row]) < STANDSTILL_OMEGA_RADPS


def test_a_pull_at_speed_brakes_and_reverses_only_after_a_new_pull() -> None:
    """Full forward, then pulled back: the vehicle stops (no reverse); centred and
    pulled again at standstill: it reverses at up to the reverse limit."""
    c = run_stick([(0.0, 0.0, 0.0), (1.4, 0.0, 1.0), (3.0, 0.0, -1.0), (5.0, 0.0, 0.0),
                   (5.3, 0.0, -1.0)], 7.0)
    t, v = c["t_s"], c["v_cmd_mps"]
    assert v[(t > 2.5) & (t < 3.0)].min() > 1.0
    braking = (t >= 3.0) & (t < 5.0)
    assert v[braking].min() >= 0.0 and v[(t > 4.5) & (t < 5.0)].max() == 0.0
    assert v[t > 6.5].max() == pytest.approx(-V_BACK_MAX_MPS, abs=0.005)  # 1 mV noise


def test_vehicle_file_refuses_missing_joystick_channels(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    src = (VEHICLE_DIR / "qolo_joystick.yaml").read_text()
    bad.write_text(src.replace("channel: joy_y,", "channel: joy_z,"))
    with pytest.raises(ConfigError, match=r"joystick\.y\.channel.*joy_z.*not in channels"):
        load_vehicle(bad)
