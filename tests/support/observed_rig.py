"""A scenario run in the in-process rig with the bus observer (process mode's eyes)
reading every frame the controller's link sends or receives and its status frames:
what the observer reconstructs, beside what the controller recorded."""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path
from typing import NamedTuple

import can
import numpy as np

from firmware_bridge.can import status as sf
from firmware_bridge.clock import SimClock
from firmware_bridge.config import VehicleConfig
from firmware_bridge.scheduler import Scheduler
from hil.dut.bus_observer import BusObserver, Observation
from hil.dut.rig import Rig
from hil.run.runner import drive_actions, prepare_inputs
from hil.scenario.load import load_scenario


class ObservedRun(NamedTuple):
    vehicle: VehicleConfig
    #: the controller's own record (the rig's recorder), column by column
    columns: dict[str, np.ndarray]
    #: the observer's ticks by their time (ns), the shutdown's stop after the end left out
    ticks: dict[int, Observation]
    observer: BusObserver
    #: every frame the observer read, in bus order, stamped with run time (s)
    frames: list[can.Message]


def observed_run(path: Path) -> ObservedRun:
    """The scenario at ``path`` in the rig, observed from its frames alone."""
    scn = load_scenario(path)
    vehicle = scn.resolved.vehicle
    with tempfile.TemporaryDirectory() as tmp:
        profile, adc, rng = prepare_inputs(scn, vehicle, Path(tmp), scn.seed)
    sched = Scheduler(SimClock())
    obs = BusObserver(vehicle)
    frames: list[can.Message] = []

    def tap(msg: can.Message) -> None:
        frames.append(copy.deepcopy(msg))   # the link packs its next frames in place
        obs.on_frame(msg)
    # every frame the controller's link sends or receives, stamped with run time, in
    # bus order (the rig's frame tap), plus the status frames (their log callback)
    rig = Rig(vehicle, profile, adc, sched, sim_params=scn.drives, rng=rng, frame_stats=False,
              frame_tap=tap)
    rig.controller.status = sf.StatusPublisher(
        rig.bus, sf.status_period_ticks(vehicle), log=tap,
        event_gap_ticks=sf.status_event_gap_ticks(vehicle))
    rig.add_actions(drive_actions(rig, scn))
    rig.add_tasks()
    end = round(scn.duration_s * 1e9)
    try:
        sched.run(end)
    finally:
        rig.shutdown(end)
    ticks = {round(o.t_s * 1e9): o for o in obs.finish() if o.t_s < scn.duration_s}
    return ObservedRun(vehicle, dict(rig.recorder.finish().columns), ticks, obs, frames)


__all__ = ["ObservedRun", "observed_run"]
