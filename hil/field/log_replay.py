"""Process replay of a flight recording (openpilot's process_replay, for Qolo).

The recorded inputs go through the *current* controller in simulated time, tick by
tick at the recorded tick times, with the recorded vehicle file and profile (or
given ones of the same vehicle and rider): every ADC sample becomes visible at the
intent tick that first read it (:class:`LogAdc`), every received CAN frame is put on
the bus of the motion tick that polled it, and the program's own acts (a stop
requested by a signal, an emergency stop) are repeated when they were recorded.
After each tick its outputs are compared with the recorded ones: at an intent tick
``v_ref``/``omega_ref``; at a motion tick the state, the limited command, both wheel
commands, the frames sent per drive and their bytes. The first difference is the
divergence (time, signal, recorded, now); the run's own table is judged by the
always-on checks.

A recording cut short (SIGKILL, power cut) replays up to its last whole motion tick;
one whose recorder dropped records (a full queue: its ``/qolo/log`` note) up to the
first record dropped.
"""

from __future__ import annotations

import bisect
import dataclasses
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.can.adc_debug import ADC_DEBUG_FRAME_ID
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.clock import SimClock
from firmware_bridge.config import CanConfig, RiderProfile, VehicleConfig, load_profile
from firmware_bridge.config.files import check_vehicle_file
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.recorder.reader import Recording
from firmware_bridge.recorder.recorder import DROPPED_NOTE
from firmware_bridge.recorder.schemas import MotionRecord, decode_intent_refs
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState
from firmware_bridge.yamlio import load_model
from hil.checks.always_on import CheckStream
from hil.checks.base import CheckContext
from hil.dut.rig import Rig
from hil.record.results import CheckResult

NS_PER_S = 1_000_000_000
#: the program's own acts on the controller, repeated where recorded (by fault kind)
EXTERNAL_FAULTS = (FaultKind.STOP_REQUESTED, FaultKind.ESTOP_REQUESTED)

#: the controller's own frames that are not the drives' commands: the status and the ADC
#: debug frame (on when the recorded vehicle file turned it on), not compared
_NOT_COMPARED = frozenset({STATUS_FRAME_ID, ADC_DEBUG_FRAME_ID})


class LogAdc(AdcSource):
    """The recorded samples, each visible from the intent tick that first read it.

    ``add(visible_ns, sample)`` in time order; :meth:`read` returns the newest sample
    visible at ``now_ns`` (with its own recorded sample time), or None before the first.
    """

    def __init__(self, channels: tuple[str, ...]) -> None:
        self.channels = channels
        self._vis: list[int] = []
        self._samples: list[AdcSample] = []

    def add(self, visible_ns: int, sample: AdcSample) -> None:
        self._vis.append(visible_ns)
        self._samples.append(sample)

    def read(self, now_ns: int) -> AdcSample | None:
        i = bisect.bisect_right(self._vis, now_ns) - 1
        if i < 0:
            return None
        if i > 64:  # keep the list short: reads go forward in time
            del self._vis[:i - 1], self._samples[:i - 1]
            i = 1
        return self._samples[i]


@dataclass(frozen=True)
class Divergence:
    """The first tick where the replay differs from the recording."""

    t_s: float
    signal: str
    recorded: Any
    now: Any

    def __str__(self) -> str:
        return (f"t = {self.t_s:.6f} s: {self.signal} recorded {_show(self.recorded)}, "
                f"now {_show(self.now)}")


def _show(x: Any) -> str:
    if isinstance(x, float):
        return repr(x)  # every digit: two values that print alike are alike
    if isinstance(x, bytes | bytearray):
        return x.hex()
    return str(x)


@dataclass
class ReplayReport:
    """What a replay found."""

    motion_ticks: int = 0
    intent_ticks: int = 0
    differing_ticks: int = 0
    divergence: Divergence | None = None
    checks: list[CheckResult] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    end_s: float = 0.0

    @property
    def matches(self) -> bool:
        return self.divergence is None

    def as_dict(self) -> dict[str, Any]:
        d = self.divergence
        return {"matches": self.matches, "motion_ticks": self.motion_ticks,
                "intent_ticks": self.intent_ticks, "differing_ticks": self.differing_ticks,
                "end_s": self.end_s, "notes": self.notes,
                "divergence": None if d is None else {
                    "t_s": d.t_s, "signal": d.signal, "recorded": _show(d.recorded),
                    "now": _show(d.now)},
                "checks": [dataclasses.asdict(c) for c in self.checks]}


def recorded_config(rec: Recording, vehicle_path: Path | None = None,
                    profile_path: Path | None = None) -> tuple[VehicleConfig, RiderProfile]:
    """The vehicle and profile a recording was made with, or the given files (which must
    be of the recorded vehicle and rider).

    Raises:
        ConfigError: a file is bad, or is of another vehicle or rider than recorded.
    """
    first = str(rec.paths[0])
    with tempfile.TemporaryDirectory(prefix="qolo-replay-") as tmp:
        vp = Path(tmp) / "vehicle.yaml"
        vp.write_text(rec.vehicle_text, encoding="utf-8")
        pp = Path(tmp) / "profile.yaml"
        pp.write_text(rec.profile_text, encoding="utf-8")
        try:
            recorded_v = check_vehicle_file(load_model(vp, VehicleConfig), vp)
            recorded_p = load_profile(pp, recorded_v)
        except ConfigError as err:
            raise ConfigError(first, f"vehicle.yaml/profile.yaml:{err.key}",
                              f"the recorded files do not load with this version "
                              f"({err.expected})") from None
    vehicle, profile = recorded_v, recorded_p
    if vehicle_path is not None:
        vehicle = check_vehicle_file(load_model(vehicle_path, VehicleConfig), vehicle_path)
        if vehicle.name != recorded_v.name:
            raise ConfigError(str(vehicle_path), "name", f"vehicle {vehicle.name!r}, but "
                              f"{first} was recorded on vehicle {recorded_v.name!r}")
    if profile_path is not None:
        profile = load_profile(profile_path, vehicle)
        if profile.rider != recorded_p.rider:
            raise ConfigError(str(profile_path), "rider", f"rider {profile.rider!r}, but "
                              f"{first} was recorded with rider {recorded_p.rider!r}")
    elif vehicle_path is not None:
        profile = load_profile_for(rec, vehicle)
    return vehicle, profile


def load_profile_for(rec: Recording, vehicle: VehicleConfig) -> RiderProfile:
    """The recorded profile, checked against ``vehicle``."""
    with tempfile.TemporaryDirectory(prefix="qolo-replay-") as tmp:
        pp = Path(tmp) / "profile.yaml"
        pp.write_text(rec.profile_text, encoding="utf-8")
        return load_profile(pp, vehicle)


class _Replay:
    """The current controller on the recorded inputs (one run)."""

    def __init__(self, rec: Recording, vehicle: VehicleConfig, profile: RiderProfile) -> None:
        self.rec = rec
        self.adc = LogAdc(tuple(vehicle.channels))
        cfg = CanConfig(interface="virtual", channel=f"replay-{uuid.uuid4().hex}",
                        bitrate=vehicle.can.bitrate)
        self.rig = Rig(vehicle, profile, self.adc, Scheduler(SimClock()), can_cfg=cfg,
                       simulate_drives=False, frame_stats=False, keep_signals=False)
        self.feeder = open_bus(cfg)
        self.ctx = CheckContext.from_vehicle(vehicle)
        self.checks = CheckStream(self.ctx, self.rig.recorder.names)
        self.rig.recorder.add_sink(self.checks.feed)
        self.report = ReplayReport(notes=list(rec.notes))
        self._rx: list[tuple[int, Any]] = []
        self._tx: list[tuple[int, bytes]] = []

    def close(self) -> None:
        self.rig.shutdown(0)
        self.feeder.shutdown()

    def _differ(self, t_ns: int, signal: str, recorded: Any, now: Any) -> bool:
        if recorded == now or (recorded != recorded and now != now):  # noqa: PLR0124 (NaN)
            return False
        if self.report.divergence is None:
            self.report.divergence = Divergence(t_ns / NS_PER_S, signal, recorded, now)
        return True

    def intent(self, t_ns: int, data: bytes) -> None:
        c = self.rig.controller
        c.intent_task(t_ns)
        self.report.intent_ticks += 1
        v_ref, omega_ref = decode_intent_refs(data)
        bad = self._differ(t_ns, "v_ref_mps", v_ref, c.v_ref_mps)
        bad |= self._differ(t_ns, "omega_ref_radps", omega_ref, c.omega_ref_radps)
        if bad:
            self.report.differing_ticks += 1

    def motion(self, m: MotionRecord) -> None:
        t = m.t_ns
        for _, msg in self._rx:
            self.feeder.send(msg)
        self._rx.clear()
        self.rig.motion_task(t)
        c = self.rig.controller
        sent: list[tuple[int, bytes]] = []
        got = self.feeder.recv(0.0)
        while got is not None:
            if got.arbitration_id not in _NOT_COMPARED:
                sent.append((got.arbitration_id, bytes(got.data)))
            got = self.feeder.recv(0.0)
        recorded_tx, self._tx = self._tx, []
        cmd = c.cmd
        bad = self._differ(t, "state", ControllerState(m.state).name, c.state.name)
        for name, a, b in (("v_cmd_mps", m.v_cmd_mps, cmd.v_mps),
                           ("omega_cmd_radps", m.omega_cmd_radps, cmd.omega_radps),
                           ("wheel_left_cmd_radps", m.wheel_left_cmd_radps, cmd.left_radps),
                           ("wheel_right_cmd_radps", m.wheel_right_cmd_radps, cmd.right_radps),
                           ("frames_sent", (m.frames_left, m.frames_right), c.cmd_frames)):
            bad |= self._differ(t, name, a, b)
        if not bad and recorded_tx != sent:
            bad = self._differ(t, "can_tx", _frames(recorded_tx), _frames(sent))
        self.report.motion_ticks += 1
        self.report.end_s = t / NS_PER_S
        if bad:
            self.report.differing_ticks += 1

    def external(self, t_ns: int, fields: tuple[Any, ...]) -> None:
        """A recorded transition: the program's own acts are repeated."""
        _src, _dst, _reason, kind, code, subject, detail = fields
        if not kind:
            return
        try:
            fk = FaultKind(code)
        except ValueError:
            return
        if fk not in EXTERNAL_FAULTS:
            return
        c = self.rig.controller
        cause = FaultCause(fk, subject, detail=detail)
        if fk is FaultKind.ESTOP_REQUESTED:
            c.estop(t_ns, cause)
        else:
            c.trip(cause, t_ns)

    def feed(self, records: Iterator[Any], until_ns: int | None = None) -> ReplayReport:
        """Replay ``records``; those from run time ``until_ns`` on are not (incomplete)."""
        for r in records:
            if until_ns is not None and r.t_ns >= until_ns:
                self._rx.clear()
                self._tx.clear()
                self.report.notes.append(
                    f"the recorder dropped records from t = {until_ns / NS_PER_S:.6f} s (its "
                    "queue was full): replayed up to there")
                break
            topic = r.topic
            if topic == "/qolo/motion":
                self.motion(r.fields)
            elif topic == "/can/rx":
                self._rx.append((r.t_ns, _message(r.fields, r.t_ns)))
            elif topic == "/can/tx":
                _t, fid, _, _, _, data = r.fields
                if fid not in _NOT_COMPARED:
                    self._tx.append((fid, data))
            elif topic == "/qolo/adc":
                t_sample, values = r.fields
                self.adc.add(r.t_ns, AdcSample(t_sample, values))
            elif topic == "/qolo/intent":
                self.intent(r.t_ns, r.fields)
            elif topic == "/qolo/transition":
                self.external(r.t_ns, r.fields)
        if self._rx or self._tx:
            self.report.notes.append("frames after the last motion tick (the stop sent on "
                                     "exit, or a tick cut short) are not compared")
        self.rig.recorder.flush()
        self.report.checks = self.checks.results(self.rig.recorder.events)
        return self.report


def _frames(frames: list[tuple[int, bytes]]) -> str:
    return " ".join(f"{fid:03X}#{data.hex()}" for fid, data in frames) or "(none)"


def _message(fields: tuple[Any, ...], t_ns: int) -> can.Message:
    _, fid, rtr, ext, err, data = fields
    return can.Message(timestamp=t_ns / NS_PER_S, arbitration_id=fid, is_remote_frame=rtr,
                       is_extended_id=ext, is_error_frame=err, data=data, dlc=len(data))


def first_drop_ns(rec: Recording) -> int | None:
    """Run time (ns) of the first record the recorder dropped (its ``/qolo/log`` note),
    or None: the recording is whole up to there."""
    first: int | None = None
    for r in rec.records(frozenset({"/qolo/log"})):
        text = r.fields
        if text.startswith(DROPPED_NOTE):
            t = int(text[len(DROPPED_NOTE):].split()[0])
            first = t if first is None else min(first, t)
    return first


def replay_recording(rec: Recording, vehicle: VehicleConfig, profile: RiderProfile,
                     *, signals_csv: Path | None = None) -> ReplayReport:
    """Replay a recording through the current controller (see the module docstring).

    Args:
        signals_csv: also write the replayed run's signal table there.

    Raises:
        ConfigError: a chunk of the recording is corrupt.
    """
    r = _Replay(rec, vehicle, profile)
    csv = None
    if signals_csv is not None:
        from hil.record.signals import CsvSink
        csv = CsvSink(signals_csv, r.rig.recorder.names)
        r.rig.recorder.add_sink(csv.write_chunk)
    try:
        wanted = frozenset({"/qolo/motion", "/qolo/intent", "/qolo/adc", "/can/rx", "/can/tx",
                            "/qolo/transition"})
        return r.feed(rec.records(wanted), first_drop_ns(rec))
    finally:
        r.close()
        if csv is not None:
            csv.close()


__all__ = ["Divergence", "LogAdc", "ReplayReport", "first_drop_ns", "recorded_config",
           "replay_recording"]
