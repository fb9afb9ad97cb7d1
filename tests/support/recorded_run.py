"""A scenario run in-process (simulated time, simulated drives) with the vehicle's flight
recorder tapped in as the program taps it: an exact, repeatable recording for the replay,
scenario-from-log and recorder tests."""

from __future__ import annotations

import time
from pathlib import Path

from firmware_bridge.clock import SimClock
from firmware_bridge.controller import Transition
from firmware_bridge.recorder import FlightRecorder, SessionInfo
from firmware_bridge.recorder.files import recording_files
from firmware_bridge.scheduler import Scheduler
from hil.dut.rig import Rig
from hil.run.runner import prepare_inputs
from hil.scenario.load import load_scenario

NS_PER_S = 1_000_000_000


def record_scenario(scenario: Path, folder: Path, *, stop_requested_s: float | None = None,
                    wait_for_writer: bool = True, **cfg: object) -> list[Path]:
    """Run ``scenario`` and record it into ``folder``; the recording's files, in order.

    ``stop_requested_s``: trip STOP_REQUESTED then (as a SIGTERM does in the program).
    ``wait_for_writer``: simulated time outruns the writer thread; wait for it whenever
    a quarter of the queue is used (False: the queue fills and records are dropped).
    ``cfg``: ``recorder:`` overrides (e.g. ``max_file_bytes``).
    """
    from firmware_bridge.faults import FaultCause, FaultKind

    scn = load_scenario(scenario)
    res = scn.resolved
    vehicle = res.vehicle
    v_rec = vehicle.recorder.model_copy(update={"fsync": False, **cfg})
    profile, adc, rng_sim = prepare_inputs(scn, vehicle, folder / "inputs", scn.seed)
    sched = Scheduler(SimClock())
    info = SessionInfo(session_id="0123456789abcdef" * 2, origin_unix_ns=1_700_000_000 * NS_PER_S,
                       vehicle_name=vehicle.name,
                       vehicle_text=res.vehicle_path.read_text(encoding="utf-8"),
                       profile_text=(res.profile_path.read_text(encoding="utf-8")
                                     if res.profile_path is not None else ""),
                       rider=profile.rider, channels=tuple(vehicle.channels),
                       motion_rate_hz=vehicle.motion.rate_hz,
                       intent_rate_hz=vehicle.intent.rate_hz, program="tests")
    rec = FlightRecorder(v_rec, folder, info, vehicle.geometry)
    rig = Rig(vehicle, profile, adc, sched, frame_tap=rec.on_frame, frame_stats=False,
              keep_signals=False, sim_params=scn.drives, rng=rng_sim)
    c = rig.controller
    shown = rig._on_transition

    def on_transition(tr: Transition) -> None:
        shown(tr)
        rec.on_transition(tr)
    c.on_transition = on_transition
    stop_ns = None if stop_requested_s is None else round(stop_requested_s * NS_PER_S)
    intent = rec.tap_intent(c)  # the program's taps, as qolo-controller wraps its tasks
    tapped_motion = rec.tap_motion(c)
    sims = rig.sims
    assert sims is not None

    def motion(t: int) -> None:
        sims.tick(t)
        tapped_motion(t)
        rig.record_task(t)
        if stop_ns is not None and t >= stop_ns and not c.fault_latched:
            c.trip(FaultCause(FaultKind.STOP_REQUESTED, detail="signal SIGTERM"), t)
    sched.add_task("intent", vehicle.intent.rate_hz, intent, order=20)
    sched.add_task("motion", vehicle.motion.rate_hz, motion, order=30)
    if wait_for_writer:
        def drain(_t: int) -> None:
            while rec.backlog > v_rec.queue_records // 4:
                time.sleep(0.002)
        sched.add_task("drain", 50, drain, order=99)
    rec.start()
    try:
        sched.run(until_ns=round(scn.duration_s * NS_PER_S))
    finally:
        rig.shutdown(sched.clock.now_ns())
        rec.close()
    return sorted(recording_files(folder), key=lambda p: p.name)
