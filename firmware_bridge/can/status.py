"""The controller's own status frame on the bus (``qolo_controller.dbc``).

One classic frame, ``Qolo_Status`` (id 0x7E0, DLC 8, little-endian signals),
sent by the controller's motion task every ``status.period_ns`` (vehicle file,
default 20 ms) and, in between, at once when the state, the fault cause or the
backward gate changes (event frames, at most one per ``status.event_min_gap_ns``,
default 40 ms; a change inside the gap is sent when the gap has passed, unless a
periodic frame carried it first): state, the latched fault cause (:class:`FaultKind` codes, the
DBC's value table), backward gate, intent active, a 2-bit alive counter, the
limited command (v, ω), COP δ and drive pressure P. Any CAN tool with the DBC
(``cantools decode``, SavvyCAN, ``python -m can.viewer``) can watch the
controller; the bench's process mode observes the controller through it.

Bit layout (start bit | length, Intel order; scale):

======================  ====================  =================
State 0|4               BackwardGate 4|1      IntentActive 5|1
AliveCounter 6|2        FaultCause 8|8
VCmd 16|12 signed 0.001 m/s                    OmegaCmd 28|12 signed 0.001 rad/s
Cop 40|10 signed 0.002                         Pressure 50|14 unsigned 0.5
======================  ====================  =================

Only one frame (besides the ADC debug frame a vehicle file may turn on for a bench,
:mod:`firmware_bridge.can.adc_debug`, counted in the same budget): at 500 kbit/s the
drives' cyclic traffic is already about a third of the bus, and the budget
(``status.bus_load_max``, 35 %) leaves room for one 8-byte frame every 20 ms plus
event frames at most every 40 ms, counted at
that worst-case rate (:func:`check_status_config`, run at vehicle load by the
drive protocol's ``check_vehicle``): 34.97 % for the shipped vehicle.

The encoder here is plain ``struct`` (no cantools on the hot path); a test
proves it byte-identical to cantools over the whole signal ranges. Physical
values outside a signal's range are clamped to it (the vehicle file is refused
at load if ``v_max``/``ω_max`` do not fit).
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can

from firmware_bridge.can.adc_debug import (
    ADC_DEBUG_FRAME_ID,
    MAX_CHANNELS,
    AdcDebugPublisher,
    adc_debug_traffic,
)
from firmware_bridge.can.busload import CyclicFrame, load_fraction
from firmware_bridge.can.frame import Frame
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.registry import DRIVE_PROTOCOLS

if TYPE_CHECKING:
    from firmware_bridge.config.vehicle import VehicleConfig

log = logging.getLogger(__name__)

STATUS_DBC_PATH = Path(__file__).with_name("qolo_controller.dbc")
STATUS_FRAME_ID = 0x7E0
STATUS_DLC = 8
STATUS_MESSAGE = "Qolo_Status"
#: every arbitration id the controller sends (standard 11-bit ids)
#: the guided calibration's prompt frame (firmware_bridge.can.prompt, same DBC)
PROMPT_FRAME_ID = 0x7E1
#: the ADC debug frame (firmware_bridge.can.adc_debug, same DBC; off by default)
CONTROLLER_FRAME_IDS = frozenset({STATUS_FRAME_ID, PROMPT_FRAME_ID, ADC_DEBUG_FRAME_ID})

_U64 = struct.Struct("<Q")
V_SCALE = 0.001        # m/s per count (VCmd), rad/s per count (OmegaCmd)
COP_SCALE = 0.002
P_SCALE = 0.5
_V_MIN, _V_MAX = -2048, 2047          # 12-bit signed
_COP_MIN, _COP_MAX = -512, 511        # 10-bit signed
_P_MAX = (1 << 14) - 1                # 14-bit unsigned
V_RANGE = (_V_MIN * V_SCALE, _V_MAX * V_SCALE)


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """The physical content of one status frame (units in the names)."""

    state: int
    fault_cause: int
    backward_gate: bool
    intent_active: bool
    alive_counter: int
    v_cmd_mps: float
    omega_cmd_radps: float
    cop: float
    pressure: float


def _raw(x: float, scale: float, lo: int, hi: int) -> int:
    if x != x:  # noqa: PLR0124  # NaN: never on the wire
        return 0
    r = round(x / scale)
    return lo if r < lo else min(r, hi)


def encode_status(st: ControllerStatus) -> bytes:
    """The 8 payload bytes of a status frame (clamped to the signal ranges)."""
    v = _raw(st.v_cmd_mps, V_SCALE, _V_MIN, _V_MAX) & 0xFFF
    w = _raw(st.omega_cmd_radps, V_SCALE, _V_MIN, _V_MAX) & 0xFFF
    cop = _raw(st.cop, COP_SCALE, _COP_MIN, _COP_MAX) & 0x3FF
    p = _raw(st.pressure, P_SCALE, 0, _P_MAX)
    word = ((st.state & 0xF) | (st.backward_gate & 1) << 4 | (st.intent_active & 1) << 5
            | (st.alive_counter & 0x3) << 6 | (st.fault_cause & 0xFF) << 8
            | v << 16 | w << 28 | cop << 40 | p << 50)
    return _U64.pack(word)


def _signed(x: int, bits: int) -> int:
    return x - (1 << bits) if x & (1 << (bits - 1)) else x


def decode_status(data: bytes | bytearray) -> ControllerStatus:
    """Decode 8 payload bytes (the inverse of :func:`encode_status`).

    Raises:
        ValueError: not exactly 8 bytes.
    """
    if len(data) != STATUS_DLC:
        raise ValueError(f"status frame needs {STATUS_DLC} bytes, got {len(data)}")
    (word,) = _U64.unpack(bytes(data))
    return ControllerStatus(
        state=word & 0xF, backward_gate=bool(word >> 4 & 1), intent_active=bool(word >> 5 & 1),
        alive_counter=word >> 6 & 0x3, fault_cause=word >> 8 & 0xFF,
        v_cmd_mps=_signed(word >> 16 & 0xFFF, 12) * V_SCALE,
        omega_cmd_radps=_signed(word >> 28 & 0xFFF, 12) * V_SCALE,
        cop=_signed(word >> 40 & 0x3FF, 10) * COP_SCALE, pressure=(word >> 50) * P_SCALE)


def build_status_frame(st: ControllerStatus, t_ns: int) -> Frame:
    """The status frame (timestamp = run time ``t_ns / 1e9`` s), marked as sent
    (``is_rx`` False: a log or a recorder tapping it files it as transmitted); no I/O."""
    return Frame(arbitration_id=STATUS_FRAME_ID, is_extended_id=False, data=encode_status(st),
                 timestamp=t_ns / 1e9, is_rx=False)


# -- fault causes as codes -------------------------------------------------------------
def fault_kind_of(cause: FaultCause | None) -> FaultKind:
    """The :class:`FaultKind` of a latched cause (NONE when nothing is latched)."""
    return FaultKind.NONE if cause is None else cause.kind


# -- the publisher -------------------------------------------------------------------------
class StatusPublisher:
    """Sends the controller's status frame every ``period_ticks`` motion ticks, and
    at once when state, fault cause or backward gate change (``event_gap_ticks``).

    Called by :meth:`Controller.motion_task` after each tick with the controller
    itself (read-only). A failed send is counted (``tx_errors``) and never
    raises: the status frame is not on the safety path (the drive commands on
    the same bus trip the link watchdog if the bus fails).

    Args:
        bus: the python-can bus the drives are on.
        period_ticks: motion ticks per status frame (``status_period_ticks``).
        log: called with each frame sent (e.g. the CAN log), as the drive protocol does.
        event_gap_ticks: motion ticks at least between two event frames
            (``status_event_gap_ticks``); None: periodic frames only.
        adc_debug: the ADC debug frames' publisher, ticked after the status
            (:class:`~firmware_bridge.can.adc_debug.AdcDebugPublisher`), or None (off).
    """

    __slots__ = ("_bus", "_counter", "_event_gap", "_last_event_n", "_log", "_n", "_sent_key",
                 "adc_debug", "period_ticks", "tx_errors", "tx_events", "tx_frames")

    def __init__(self, bus: can.BusABC, period_ticks: int, *,
                 log: Callable[[can.Message], None] | None = None,
                 event_gap_ticks: int | None = None,
                 adc_debug: AdcDebugPublisher | None = None) -> None:
        if period_ticks < 1:
            raise ValueError(f"period_ticks must be >= 1 (got {period_ticks})")
        if event_gap_ticks is not None and event_gap_ticks < 1:
            raise ValueError(f"event_gap_ticks must be >= 1 (got {event_gap_ticks})")
        self._bus = bus
        self._log = log
        self.period_ticks = period_ticks
        self._event_gap = event_gap_ticks
        self._n = 0
        self._counter = 0
        self._last_event_n: int | None = None
        self._sent_key: tuple[int, int, bool] | None = None
        self.tx_frames = 0
        self.tx_events = 0   # of tx_frames, those sent for a change (not the period)
        self.tx_errors = 0
        self.adc_debug = adc_debug

    def tick(self, controller: Any, t_ns: int) -> None:
        """Count one motion tick; on every ``period_ticks``-th, send the status; in
        between, send it when state, fault cause or gate differ from the last frame
        sent and the last event frame is ``event_gap_ticks`` old or more; then the ADC
        debug publisher's tick, when there is one."""
        self._tick(controller, t_ns)
        if self.adc_debug is not None:
            self.adc_debug.tick(controller, t_ns)

    def _tick(self, controller: Any, t_ns: int) -> None:
        n = self._n
        self._n = n + 1
        if n % self.period_ticks == 0:
            self.send_now(controller, t_ns)
            return
        if self._event_gap is None or _key_of(controller) == self._sent_key:
            return
        last = self._last_event_n
        if last is not None and n - last < self._event_gap:
            return   # pending: sent when the gap has passed (or by the next periodic frame)
        self._last_event_n = n
        if self.send_now(controller, t_ns):
            self.tx_events += 1

    def send_now(self, controller: Any, t_ns: int) -> bool:
        """Send the status at once (e.g. the last one before the program exits);
        True when sent."""
        frame = build_status_frame(status_of(controller, self._counter), t_ns)
        self._counter = (self._counter + 1) & 0x3
        self._sent_key = _key_of(controller)
        try:
            self._bus.send(frame)
        except (can.CanError, OSError):
            self.tx_errors += 1
            return False
        self.tx_frames += 1
        if self._log is not None:
            self._log(frame)
        return True


def _key_of(controller: Any) -> tuple[int, int, bool]:
    """What an event frame is sent for: state, fault cause code, backward gate."""
    return (int(controller.state), int(fault_kind_of(controller.fault_cause)),
            bool(controller.gate_open))


def status_of(controller: Any, counter: int) -> ControllerStatus:
    """The status of a :class:`~firmware_bridge.controller.Controller` now."""
    intent = controller.intent
    cmd = controller.cmd
    return ControllerStatus(
        state=int(controller.state), fault_cause=int(fault_kind_of(controller.fault_cause)),
        backward_gate=bool(controller.gate_open), intent_active=bool(intent.active),
        alive_counter=counter, v_cmd_mps=cmd.v_mps, omega_cmd_radps=cmd.omega_radps,
        cop=intent.cop, pressure=intent.pressure)


# -- configuration checks (run at vehicle load) ----------------------------------------------
def drive_frame_ids(vehicle: VehicleConfig) -> dict[int, str]:
    """Every arbitration id the configured drives may use, with what uses it (their
    protocol's ``frame_ids``, found through the registry)."""
    ids: dict[int, str] = DRIVE_PROTOCOLS.load(vehicle.drive.protocol).frame_ids(vehicle)
    return ids


def status_traffic(vehicle: VehicleConfig) -> list[CyclicFrame]:
    """The controller's own frames: the periodic status, the event frames at their
    worst-case rate (one per ``status.event_min_gap_ns``) and, when on, the ADC debug
    frames."""
    st = vehicle.status
    return [CyclicFrame(STATUS_MESSAGE, 1e9 / st.period_ns, STATUS_DLC),
            CyclicFrame(f"{STATUS_MESSAGE} (events)", 1e9 / st.event_min_gap_ns, STATUS_DLC),
            *adc_debug_traffic(vehicle)]


def status_period_ticks(vehicle: VehicleConfig) -> int:
    """Motion ticks per status frame (``status.period_ns`` × motion rate / 1e9)."""
    return vehicle.status.period_ns * vehicle.motion.rate_hz // 1_000_000_000


def status_event_gap_ticks(vehicle: VehicleConfig) -> int:
    """Motion ticks at least between two event frames (``status.event_min_gap_ns``)."""
    return vehicle.status.event_min_gap_ns * vehicle.motion.rate_hz // 1_000_000_000


def check_status_config(vehicle: VehicleConfig, drive_ids: dict[int, str],
                        drive_traffic: list[CyclicFrame], *, file: str) -> None:
    """Refuse a vehicle whose status frames would clash with the drives' ids
    (``drive_ids``, as their protocol's ``frame_ids`` gives them), not fit, or overload
    the bus beside the drives' cyclic traffic (``drive_traffic``).

    Raises:
        ConfigError: naming ``file``, the key and why (no line: the loader adds it).
    """
    st = vehicle.status
    periods = [("period_ns", st.period_ns), ("event_min_gap_ns", st.event_min_gap_ns)]
    if st.adc_debug_period_ns is not None:
        periods.append(("adc_debug_period_ns", st.adc_debug_period_ns))
        if len(vehicle.channels) > MAX_CHANNELS:
            raise ConfigError(file, "status.adc_debug_period_ns", f"the ADC debug frame "
                              f"carries at most {MAX_CHANNELS} channels, the vehicle has "
                              f"{len(vehicle.channels)}")
    for key, val in periods:
        ticks_x_1e9 = val * vehicle.motion.rate_hz
        if ticks_x_1e9 % 1_000_000_000 or ticks_x_1e9 < 1_000_000_000:
            raise ConfigError(file, f"status.{key}", f"must be a whole number of motion "
                              f"periods (motion.rate_hz {vehicle.motion.rate_hz}), got {val}")
    for fid in sorted(CONTROLLER_FRAME_IDS):
        if fid in drive_ids:
            raise ConfigError(file, drive_ids[fid].split(" ")[0], f"the controller's status "
                              f"frame 0x{fid:03X} ({STATUS_DBC_PATH.name}) lies in this "
                              "drive's ids (choose another node id)")
    lim = vehicle.limits
    for key, speed in (("v_max_mps", lim.v_max_mps), ("omega_max_radps", lim.omega_max_radps)):
        if speed > V_RANGE[1]:
            raise ConfigError(file, f"limits.{key}", f"{speed:g} does not fit the status "
                              f"frame (at most {V_RANGE[1]:g})")
    debug = adc_debug_traffic(vehicle)
    own = status_traffic(vehicle)
    load = load_fraction([*drive_traffic, *own], vehicle.can.bitrate)
    without_debug = load_fraction([*drive_traffic, *own[:len(own) - len(debug)]],
                                  vehicle.can.bitrate)
    if debug and without_debug <= st.bus_load_max < load:
        raise ConfigError(file, "status.adc_debug_period_ns", f"the ADC debug frames (every "
                          f"{st.adc_debug_period_ns} ns) would take the bus load to "
                          f"{load:.1%} at {vehicle.can.bitrate} bit/s (worst-case stuffing), "
                          f"over status.bus_load_max {st.bus_load_max:.0%} (a longer period, "
                          "or a bench vehicle with a larger budget)")
    if load > st.bus_load_max:
        raise ConfigError(file, "status.period_ns", f"the bus load with the status frames "
                          f"(period {st.period_ns} ns, event frames at most every "
                          f"{st.event_min_gap_ns} ns) would be {load:.1%} at "
                          f"{vehicle.can.bitrate} bit/s (worst-case stuffing), "
                          f"over status.bus_load_max {st.bus_load_max:.0%}")


def load_status_dbc() -> Any:
    """The controller's DBC as a cantools database (tools and tests only)."""
    import cantools

    return cantools.database.load_file(str(STATUS_DBC_PATH), strict=True)


__all__ = ["CONTROLLER_FRAME_IDS", "PROMPT_FRAME_ID", "STATUS_DBC_PATH", "STATUS_DLC", "STATUS_FRAME_ID",
           "ControllerStatus", "StatusPublisher", "build_status_frame", "check_status_config",
           "decode_status", "drive_frame_ids", "encode_status", "fault_kind_of",
           "load_status_dbc", "status_event_gap_ticks", "status_of", "status_period_ticks",
           "status_traffic"]
