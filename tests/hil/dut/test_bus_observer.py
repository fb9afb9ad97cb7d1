"""The bus observer (process mode's eyes) against the in-process rig: what it
reconstructs from the frames alone equals what the controller did, tick by tick."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.can import status as sf
from firmware_bridge.clock import SimClock
from firmware_bridge.scheduler import Scheduler
from hil.dut.bus_observer import BusObserver
from hil.dut.rig import Rig
from hil.run.runner import prepare_inputs
from hil.scenario.load import load_scenario
from tests.support.observed_rig import observed_run


@pytest.mark.parametrize("path", ["scenarios/backward/one_thumb.yaml",
                                  "scenarios/faults/sensor_nan.yaml"])
def test_observed_ticks_equal_the_recorded_ones(path: str) -> None:
    vehicle, c, by_t, obs, _ = observed_run(Path(path))
    sent = np.array([round(t * 1e9) in by_t for t in c["t_s"]])
    # every tick the recorder counted frames in was seen on the bus, at its time
    counted = (c["cmd_frames_left"] == 1) & (c["cmd_frames_right"] == 1)
    assert not (counted & ~sent).any() and counted.sum() > 0
    ticks = [by_t[round(t * 1e9)] for t in c["t_s"][sent]]
    f32 = np.float32
    for name, got in (("wheel_left_cmd_radps", [o.left_radps for o in ticks]),
                      ("wheel_right_cmd_radps", [o.right_radps for o in ticks])):
        want = c[name][sent]
        # float32 on the wire, then back through the gear ratio
        assert np.allclose(got, want.astype(f32), rtol=2e-7, atol=1e-9), name
    assert np.allclose([o.v_cmd_mps for o in ticks], c["v_cmd_mps"][sent], atol=1e-6)
    fresh = [(i, o) for i, o in enumerate(ticks) if o.status_fresh]
    assert len(fresh) >= len(ticks) // sf.status_period_ticks(vehicle) - 1
    rows = np.flatnonzero(sent)
    for i, o in fresh:
        r = rows[i]
        assert o.status is not None
        assert o.status.state == int(c["state"][r])
        assert o.status.backward_gate == bool(c["backward_gate"][r])
        assert (o.status.fault_cause != 0) == bool(c["fault_latched"][r])
        assert o.status.intent_active == bool(c["intent_active"][r])
        assert o.status.pressure == pytest.approx(c["pressure"][r], abs=0.26)
    # every change of state / gate is on the bus at once, or within the event gap
    bound = min(sf.status_event_gap_ticks(vehicle), sf.status_period_ticks(vehicle))
    seen = [(o.status.state, o.status.backward_gate) if o.status else None for o in ticks]
    truth = list(zip(c["state"][rows].astype(int).tolist(),
                     c["backward_gate"][rows].astype(bool).tolist(), strict=True))
    changes = [i for i in range(1, len(truth)) if truth[i] != truth[i - 1]]
    assert changes
    at_once = 0
    for i in changes:
        window = range(i, min(i + bound + 1, len(truth)))
        assert any(seen[j] == truth[i] for j in window) or any(
            truth[j] != truth[i] for j in window), (i, truth[i])
        at_once += seen[i] == truth[i]
    assert at_once >= 1   # event frames, not only the period, carry a change
    assert obs.ignored > 0   # the drives' heartbeats and the like are not ours
    assert all(o.frames_left >= 1 and o.frames_right >= 1 for o in ticks)


def test_the_controllers_adc_debug_frames_are_its_own_not_ignored() -> None:
    from firmware_bridge.can.adc_debug import build_adc_debug_frames
    from firmware_bridge.config import load_vehicle

    obs = BusObserver(load_vehicle("qolo"))
    for f in build_adc_debug_frames([100.0] * 7, 0, 0):
        obs.on_frame(f)
    assert (obs.adc_debug_frames, obs.ignored) == (3, 0)


def test_the_rigs_adc_debug_frames_carry_the_samples_the_controller_read() -> None:
    """With ``status.adc_debug_period_ns`` on, the in-process rig sends the ADC debug frame
    as the program does: each decoded sample is the controller's newest at that tick, to
    half a 0.25 mV step."""
    from firmware_bridge.can.adc_debug import ADC_DEBUG_FRAME_ID, MV_PER_COUNT
    from hil.dut.adc_readback import AdcReadback

    scn = load_scenario(Path("scenarios/backward/one_thumb.yaml"))
    base = scn.resolved.vehicle
    vehicle = base.model_copy(update={"status": base.status.model_copy(
        update={"adc_debug_period_ns": 20_000_000})})
    with tempfile.TemporaryDirectory() as tmp:
        profile, adc, rng = prepare_inputs(scn, vehicle, Path(tmp), scn.seed)
    rb = AdcReadback(len(vehicle.channels))
    sent: list[tuple[float, ...]] = []
    holder: list[Rig] = []

    def tap(msg: object) -> None:
        import can

        assert isinstance(msg, can.Message)
        if msg.arbitration_id == ADC_DEBUG_FRAME_ID:
            rb.on_message_received(msg)
            if len(rb.samples) > len(sent):
                sample = holder[0].controller.sample
                assert sample is not None
                sent.append(sample.values)
    sched = Scheduler(SimClock())
    rig = Rig(vehicle, profile, adc, sched, sim_params=scn.drives, rng=rng, frame_stats=False,
              frame_tap=tap)
    holder.append(rig)
    rig.add_tasks()
    end = round(2.0 * 1e9)
    try:
        sched.run(end)
    finally:
        rig.shutdown(end)
    assert len(rb.samples) >= 90 and rb.incomplete == 0   # 50 per s, each sample once
    for got, want in zip(rb.samples, sent, strict=True):
        assert np.allclose(got.values_mv, want, atol=MV_PER_COUNT / 2)
