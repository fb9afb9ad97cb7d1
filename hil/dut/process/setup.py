"""Process mode's setup: what it refuses, where the program runs, its scheduling.

:func:`process_unsupported` / :func:`external_unsupported` say (one line) why a
scenario cannot run with ``--dut process`` (at all, or against external drives);
:class:`DutSetup` says which bus and whether the drives are simulated here.
"""

from __future__ import annotations

import contextlib
import os
import socket
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from firmware_bridge.config import CanConfig, VehicleConfig
from firmware_bridge.rt import apply_realtime
from hil.checks.bench import BenchParams
from hil.dut.bus_observer import observer_unsupported
from hil.dut.drive_frames import traffic_unsupported
from hil.dut.process.table import NOT_OBSERVABLE
from hil.scenario import faults as sf
from hil.scenario import schema as sc
from hil.scenario.expect import expectation_signals

NS_PER_S = 1_000_000_000
#: sanity bound on the stop of a program run without its flight recorder (the
#: read-back calibration's; not a timing check); a run's is :func:`stop_within_s`
STOP_WITHIN_S = 10.0
UDP_PORTS = (20_000, 60_000)
#: SCHED_FIFO priority for the bench's loop (and above it the controller), where
#: permitted (``--rt-priority``): on a shared machine a starved process is a
#: (correctly) detected link loss, not what the scenario tests
RT_PRIORITY = 20
#: the controller above the bench: the bench's loop must never delay a controller tick
DUT_RT_PRIORITY = 30



def process_unsupported(scn: sc.Scenario, stimulus: str = "inject") -> str | None:
    """Why a scenario cannot run with ``--dut process`` (and ``--stimulus``), or None: its
    vehicle's drive protocol is not one the bus observer reads
    (:func:`hil.dut.bus_observer.observer_unsupported`), it needs the bench's own process,
    it has a fault at the ADC's pins without ``--stimulus dac``, a closed-loop rider (it
    steers from the pose in simulated time) or a named course (its checks are judged
    in-process), a drive whose start-up fails (:data:`~hil.scenario.faults.STARTUP_FAULT_KINDS`: the program exits), or an
    expectation reads a signal the bus cannot show
    (:data:`~hil.dut.process.table.NOT_OBSERVABLE`)."""
    why = observer_unsupported(scn.resolved.vehicle)
    if why is not None:
        return why
    for f in scn.faults:
        if isinstance(f, sf.PIN_FAULTS) and stimulus != "dac":
            return f"faults: {f.kind} is a fault at the ADC's pins (--stimulus dac only)"
        if isinstance(f, sf.SensorNan):
            return (f"faults: {f.kind} cannot be injected: the injection port drops a "
                    "non-finite datagram by design (docs/inject.md); in-process only")
        if isinstance(f, sf.CanSendFailure):
            return (f"faults: {f.kind} needs the controller's own bus object "
                    "(in-process only)")
        if isinstance(f, sf.RogueSender):
            return f"faults: {f.kind} runs on the rig's simulated bus (in-process only)"
        if f.kind in sf.STARTUP_FAULT_KINDS:
            return (f"faults: {f.kind}: a drive whose start-up fails ends the program "
                    "(exit 1: at drive.startup_timeout_s for a drive that never comes up, "
                    "at once for a refused configuration), so the bus shows nothing of the "
                    "latched fault after it (in-process only)")
    if scn.calibrate is not None:
        return "calibrate: runs the calibration in the bench's process (in-process only)"
    if scn.resolved.closed_loop is not None:
        return ("rider: closed_loop: the rider steers from the vehicle's pose tick by tick in "
                "the rig's simulated time, where the bench sends a stimulus made before the "
                "run (in-process only)")
    if scn.resolved.course is not None:
        return (f"course: {scn.resolved.course.spec.name}: the course checks (gates, lap "
                "time) are judged in-process only")
    for i, e in enumerate(scn.expect):
        hidden = sorted(set(expectation_signals(e)) & set(NOT_OBSERVABLE))
        if hidden:
            return (f"expect[{i}] ({e.name}): {', '.join(hidden)} is the controller's "
                    "reference before limiting, which the bus does not carry (in-process only)")
    return None


def external_unsupported(scn: sc.Scenario) -> str | None:
    """Why a scenario cannot run with external drives (``hil bench --dut process``), or
    None: drive faults need simulated drives, and the SIGKILL scenario judges the drives'
    own stop at the instant it happens (external drives show it only in a heartbeat); the
    bench's per-drive start-up and stop checks read the protocols whose decoder reads
    their traffic (:func:`hil.dut.drive_frames.traffic_unsupported`: ODrive CAN Simple
    and CiA 402)."""
    why = traffic_unsupported(scn.resolved.vehicle)
    if why is not None:
        return why
    for i, f in enumerate(scn.faults):
        if not isinstance(f, sf.SENSOR_FAULTS):
            return f"faults[{i}]: {f.kind} needs the drives simulated in the bench"
    if scn.dut_kill_s is not None:
        return ("dut_kill_s: needs the drives simulated in the bench (external drives show "
                "their state only in their heartbeats)")
    return None


def external_program_unsupported(scn: sc.Scenario) -> str | None:
    """Why a scenario cannot run against a program the bench did not start (``hil bench
    --stimulus dac``), or None: a pin fault is set in the emulated chain, and a
    dut_freeze signals the program's process."""
    for i, f in enumerate(scn.faults):
        if isinstance(f, sf.PIN_FAULTS):
            return (f"faults[{i}]: {f.kind} is set in the emulated chain (hil run --dut "
                    "process --stimulus dac); a real bench's pins are wired")
        if isinstance(f, sf.DutFreeze):
            return (f"faults[{i}]: {f.kind} signals the program's process, which the bench "
                    "did not start")
    return None


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def fresh_group() -> str:
    return f"ff15::71:{os.getpid() & 0xFFFF:x}:{uuid.uuid4().int & 0xFFFF:x}"


@dataclass(frozen=True)
class DutSetup:
    """Where ``qolo-controller`` runs and what the bench provides around it.

    ``bus``: the CAN bus the program, the drives and the bench share (None: a
    ``udp_multicast`` group and port of its own per scenario, as ``hil run`` uses);
    ``simulate_drives``: the two drives simulated in the bench (``hil run``), or
    external (``hil bench``: real drives, or ``hil drive-sim`` processes);
    ``vehicle`` / ``vehicle_path``: the vehicle the program runs and its file (default
    the scenario's; ``hil bench`` writes its scaled vehicle); ``judge``: the vehicle
    the checks judge against (default the scenario's ``checks_vehicle`` or the vehicle
    that ran); ``should_stop``: polled every bench tick, True ends the run early
    (a stop signal); ``linger_s``: after the program exited, keep reading the bus this
    long (s) so the drives' heartbeats after its stop are seen; ``params``: the bench
    config (its ``observation:``: how exactly the bench sees the program; its
    ``jitter_bound_ns``); ``stimulus``: ``inject`` (samples to the program's injection
    port, ``--adc inject``) or ``dac`` (the electrical chain at the ADC's pins, the
    program on ``--adc ads1256``: :mod:`hil.dut.pins.chain`).
    """

    bus: CanConfig | None = None
    simulate_drives: bool = True
    vehicle: VehicleConfig | None = None
    vehicle_path: Path | None = None
    judge: VehicleConfig | None = None
    should_stop: Callable[[], bool] | None = None
    linger_s: float = 0.1
    params: BenchParams = field(default_factory=BenchParams)
    stimulus: str = "inject"
    #: the program started by the bench (False), or already running, started by the
    #: user on the vehicle computer (True: ``hil bench --stimulus dac``; the bench writes
    #: the DAC through spidev and observes the bus, it neither starts nor stops it)
    external_program: bool = False


def stop_within_s(vehicle: VehicleConfig, params: BenchParams) -> float:
    """How long after the end's SIGTERM the bench waits for the program to exit before
    it kills it, s: the bench config's ``observation.program_stop_timeout_s`` plus, when
    the vehicle records, its ``recorder.close_timeout_s`` (the program waits that long
    for its recorder's writer before it exits: a bound below it would kill a program
    doing what it was built to do)."""
    rec = vehicle.recorder
    return params.observation.program_stop_timeout_s + (
        rec.close_timeout_s if rec.enabled else 0.0)


def write_vehicle_file(vehicle: VehicleConfig, path: Path) -> Path:
    """A vehicle (the bench's scaled one, a scenario's at its ``limits_scale``) as a
    YAML file the program loads (``path``): every key, a None one too (the strict
    loader wants each present, e.g. a CiA 402 drive's ``increments_per_rev``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(vehicle.model_dump(mode="json"),
                                   sort_keys=False), encoding="utf-8")
    return path


@contextlib.contextmanager
def realtime_priority(priority: int) -> Any:
    """SCHED_FIFO ``priority`` for this process while the run lasts, where permitted;
    yields what it got: :func:`firmware_bridge.rt.apply_realtime`'s answer
    (``"priority 20"``, or ``"SCHED_FIFO refused: ..."``); the policy before is put back."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
    except (OSError, AttributeError):
        before = None
    got = apply_realtime(priority, None)["sched_fifo"]
    try:
        yield got
    finally:
        if before is not None and got.startswith("priority"):
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, *before)


__all__ = ["DUT_RT_PRIORITY", "RT_PRIORITY", "STOP_WITHIN_S", "DutSetup",
           "external_program_unsupported", "external_unsupported", "process_unsupported",
           "stop_within_s", "write_vehicle_file"]
