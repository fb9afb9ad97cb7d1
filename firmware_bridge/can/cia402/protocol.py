"""Two CiA 402 velocity drives over CANopen (``drive.protocol: cia402``).

The EDS is parsed with ``canopen`` (``import_od``, one dictionary per node, so
``$NODEID`` COB-IDs resolve); PDO layouts and value encodings come from it.
Per motion tick :meth:`Cia402Drives.command` sends each drive its RPDO1
(controlword + target velocity, packed in place with a precompiled ``struct``)
and, in cyclic synchronous velocity, the SYNC when due; :meth:`poll` reads
TPDO1 (statusword + velocity actual), TPDO2 (position actual), heartbeats,
EMCY and SDO replies. The start-up (:mod:`.startup`) is non-blocking.

Velocity on the wire: ``round(wheel_radps * gear * sign * U / (2 pi))`` with U =
60 (rpm) or ``increments_per_rev`` (increments/s), INTEGER32.

No PDO goes to a drive before this master sent it NMT start (:mod:`.startup`).
Stop: target 0 with the controlword's quick stop (the drive decelerates at its
quick stop deceleration 6085h, then disables per 605Ah). Emergency stop:
disable voltage (the bridge switches off at once, as ODrive's Estop disarms).
Both keep the RPDO alive afterwards (:mod:`.stop`): the drive monitors its RPDO
deadline in every power state. Clear errors: fault reset (controlword bit 7,
rising edge).

Feedback is protocol-neutral (:class:`DriveFeedback` ``running``, ``faulted``,
``error_code``/``error_name``, times); an EMCY with a non-zero code marks the
drive faulted at once (before its statusword says so) and is kept as a typed
:class:`FaultCause` (``DRIVE_EMERGENCY``) in :meth:`emergency`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import can
import canopen

from firmware_bridge.can.busload import CyclicFrame
from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.configure import DriveStartup, config_steps
from firmware_bridge.can.cia402.feedback import Cia402Counters, DriveState
from firmware_bridge.can.cia402.od import (
    check_vehicle,
    drive_model,
    resolve_eds,
    velocity_per_wheel_radps,
)
from firmware_bridge.can.cia402.startup import Cia402StartupMixin
from firmware_bridge.can.cia402.stop import Cia402StopMixin
from firmware_bridge.can.drive_state import LinkCounters
from firmware_bridge.can.frame import Frame
from firmware_bridge.can.protocol import (
    DriveFeedback,
    DriveProtocol,
    DriveSide,
    FrameLog,
    StartupStatus,
)
from firmware_bridge.config.drive import BaseDriveConfig
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultCause, FaultKind

if TYPE_CHECKING:
    from firmware_bridge.config.vehicle import VehicleConfig

#: CiA 301 predefined connection set: function code base of each COB-ID a node uses
_NODE_COB_BASES = {0x080: "EMCY", 0x180: "TPDO1", 0x200: "RPDO1", 0x280: "TPDO2",
                   0x300: "RPDO2", 0x380: "TPDO3", 0x400: "RPDO3", 0x480: "TPDO4",
                   0x500: "RPDO4", 0x580: "SDO tx", 0x600: "SDO rx", 0x700: "heartbeat"}
_NMT_ID, _SYNC_ID = 0x000, 0x080
# receive classes
_TPDO1, _TPDO2, _HEARTBEAT, _EMCY, _SDO = range(5)


class Cia402Drives(Cia402StopMixin, Cia402StartupMixin, DriveProtocol):
    """Two CiA 402 drives (left, right) on one python-can bus.

    Built as every :class:`~firmware_bridge.can.protocol.DriveProtocol`:
    ``Cia402Drives(bus, vehicle, log=..., max_frames_per_poll=...)``, the vehicle's
    ``drive.protocol: cia402`` (checked at load).

    Raises:
        ConfigError: the EDS or the mapping does not fit (as at load).
    """

    config_model: ClassVar[type[BaseDriveConfig]] = Cia402DriveConfig
    counters_type: ClassVar[type[LinkCounters]] = Cia402Counters
    counters: Cia402Counters

    def __init__(self, bus: can.BusABC, vehicle: VehicleConfig, *,
                 log: FrameLog | None = None, max_frames_per_poll: int = 4096) -> None:
        super().__init__(bus, vehicle, log=log, max_frames_per_poll=max_frames_per_poll)
        d = vehicle.drive
        assert isinstance(d, Cia402DriveConfig)  # checked by the base
        self.model = model = drive_model(vehicle)
        eds = str(resolve_eds(d.eds_path, None))
        ks = velocity_per_wheel_radps(d, vehicle.geometry.gear_ratio)
        self._drives: dict[DriveSide, DriveState] = {}
        for side in DriveSide:
            nid = getattr(d.node_ids, side.value)
            od = canopen.import_od(eds, nid)
            st = DriveStartup(nid, config_steps(d, model, nid, od), d.sdo_timeout_s)
            self._drives[side] = DriveState(side, nid, ks[side.value], st)
        self._left, self._right = self._drives[DriveSide.LEFT], self._drives[DriveSide.RIGHT]
        r = model.rpdo1
        self._n_rpdo = len(r.entries)
        self._i_cw, self._i_v = r.entries.index((0x6040, 0)), r.entries.index((0x60FF, 0))
        self._rpdo_codec = r.codec
        t1 = model.tpdo1
        self._t1_codec, self._t1_len = t1.codec, t1.length
        self._i_sw, self._i_va = t1.entries.index((0x6041, 0)), t1.entries.index((0x606C, 0))
        t2 = model.tpdo2
        self._t2_codec = t2.codec if t2 is not None else None
        self._i_pos = (t2.entries.index((0x6064, 0)) if t2 is not None
                       and (0x6064, 0) in t2.entries else None)
        self._vel_frames = {s: self._rpdo(dr, 0, 0) for s, dr in self._drives.items()}
        self._rx: dict[int, tuple[int, DriveState]] = {}
        self._tx_ids = {f.COB_NMT, f.COB_SYNC}
        for dr in self._drives.values():
            n = dr.node_id
            self._rx[f.COB_TPDO1 + n] = (_TPDO1, dr)
            self._rx[f.COB_TPDO2 + n] = (_TPDO2, dr)
            self._rx[f.COB_HEARTBEAT + n] = (_HEARTBEAT, dr)
            self._rx[f.COB_EMCY + n] = (_EMCY, dr)
            self._rx[f.COB_SDO_TX + n] = (_SDO, dr)
            self._tx_ids.update((f.COB_RPDO1 + n, f.COB_SDO_RX + n))
        self._csv = d.mode_of_operation == "cyclic_sync_velocity"
        self._sync_ns = round((d.sync_period_s or 0.0) * 1e9)
        if self._csv and d.sync_period_s:
            # start_blocking steps at least every SYNC (the SYNC is sent from the step)
            self._startup_poll_s = min(self._startup_poll_s, d.sync_period_s)
        self._next_sync_ns: int | None = None
        self._timeout_ns = round(self.startup_timeout_s * 1e9)
        self._t0_ns: int | None = None
        self._result: StartupStatus | None = None
        self._queued: list[Frame] = []
        self._rpdo_sent_ns: int | None = None
        #: after a stop: the controlword each drive's RPDO keeps carrying (:mod:`.stop`)
        self._keep: dict[DriveState, int] = {}

    # Load-time views and checks (no bus) -------------------------------------------------
    @classmethod
    def frame_ids(cls, vehicle: VehicleConfig) -> dict[int, str]:
        """Every COB-ID the two drives (and the NMT/SYNC master) may use, with what
        uses it."""
        out = {_NMT_ID: "NMT", _SYNC_ID: "SYNC"}
        for side in ("left", "right"):
            nid = getattr(vehicle.drive.node_ids, side)
            for base, what in _NODE_COB_BASES.items():
                out[base + nid] = f"drive.node_ids.{side} (CANopen node {nid} {what})"
        return out

    @classmethod
    def cyclic_traffic(cls, vehicle: VehicleConfig) -> list[CyclicFrame]:
        """Two drives' cyclic frames with every PDO at its worst case (DLC 8; the EDS's
        exact mapping lengths are checked, lower, at load)."""
        d = vehicle.drive
        assert isinstance(d, Cia402DriveConfig)
        fb_hz = 1.0 / d.feedback_period_s
        out = [CyclicFrame("RPDO1", 2 * vehicle.motion.rate_hz, 8),
               CyclicFrame("TPDO1", 2 * fb_hz, 8),
               CyclicFrame("heartbeat", 2 / d.heartbeat_period_s, 1)]
        if d.pdo.tpdo2:
            out.append(CyclicFrame("TPDO2", 2 * fb_hz, 8))
        if d.mode_of_operation == "cyclic_sync_velocity" and d.sync_period_s:
            out.append(CyclicFrame("SYNC", 1.0 / d.sync_period_s, 0))
        return out

    @classmethod
    def _check_files(cls, vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
        """The EDS, the mapping, the velocity unit and the drives' worst-case bus load
        (:func:`~firmware_bridge.can.cia402.od.check_vehicle`); ``eds_path`` made
        absolute."""
        return check_vehicle(vehicle, vehicle_path)

    # Introspection --------------------------------------------------------------------
    def feedback(self, side: DriveSide) -> DriveFeedback:
        return self._drives[side].fb

    def node_id(self, side: DriveSide) -> int:
        return self._drives[side].node_id

    def power_state(self, side: DriveSide) -> f.PowerState | None:
        """The drive's power state from its last statusword (None before one)."""
        return self._drives[side].power

    def emergency(self, side: DriveSide) -> FaultCause | None:
        """The drive's active EMCY as a typed cause (``DRIVE_EMERGENCY``), or None."""
        return self._drives[side].emcy

    def statusword(self, side: DriveSide) -> int | None:
        """The drive's last statusword 6041h (None before one)."""
        return self._drives[side].sw

    def position(self, side: DriveSide) -> int:
        """The last position actual value 6064h (position units), 0 before one."""
        return self._drives[side].position

    def cyclic_frame_ids(self, side: DriveSide) -> tuple[int, int]:
        """(Heartbeat 700h + node, TPDO1 180h + node) of one drive."""
        nid = self._drives[side].node_id
        return f.COB_HEARTBEAT + nid, f.COB_TPDO1 + nid

    def rebase_time(self, offset_ns: int) -> None:
        """Feedback times, the start-up's times and the SYNC schedule become
        ``t - offset_ns``."""
        super().rebase_time(offset_ns)

        def shift(t: int | None) -> int | None:
            return None if t is None else t - offset_ns
        self._t0_ns = shift(self._t0_ns)
        self._next_sync_ns = shift(self._next_sync_ns)
        self._rpdo_sent_ns = shift(self._rpdo_sent_ns)
        for dr in self._drives.values():
            dr.started_ns, dr.sw_t_ns, dr.hb_t_ns = (
                shift(dr.started_ns), shift(dr.sw_t_ns), shift(dr.hb_t_ns))
            dr.startup.rebase_time(offset_ns)

    # Pure frame builders ----------------------------------------------------------------
    @staticmethod
    def _units(dr: DriveState, wheel_radps: float) -> int:
        u = wheel_radps * dr.k
        if not -2.0**31 <= u <= 2.0**31 - 1:  # also False for NaN
            raise ValueError(f"wheel setpoint not representable: {dr.side} {wheel_radps!r} rad/s")
        return round(u)

    def _rpdo(self, dr: DriveState, controlword: int, target: int) -> Frame:
        vals = [0] * self._n_rpdo
        vals[self._i_cw], vals[self._i_v] = controlword, target
        return f.pdo_frame(f.COB_RPDO1 + dr.node_id, self._rpdo_codec.pack(*vals))

    def make_command(self, left_wheel_radps: float, right_wheel_radps: float) -> list[Frame]:
        """RPDO1 to each drive: its current controlword and the target velocity.

        Raises:
            ValueError: a setpoint is not finite or beyond INTEGER32.
        """
        ul = self._units(self._left, left_wheel_radps)
        ur = self._units(self._right, right_wheel_radps)
        return [self._rpdo(self._left, self._left.cw, ul),
                self._rpdo(self._right, self._right.cw, ur)]

    def make_stop(self) -> list[Frame]:
        """Target 0 with quick stop, to each drive."""
        return [self._rpdo(dr, f.Controlword.QUICK_STOP, 0) for dr in self._drives.values()]

    def make_estop(self) -> list[Frame]:
        """Target 0 with disable voltage (power stage off at once), to each drive."""
        return [self._rpdo(dr, f.Controlword.DISABLE_VOLTAGE, 0)
                for dr in self._drives.values()]

    def make_clear_errors(self) -> list[Frame]:
        """Fault reset (controlword bit 7) with target 0, to each drive."""
        return [self._rpdo(dr, f.Controlword.FAULT_RESET, 0) for dr in self._drives.values()]

    # Transmit ------------------------------------------------------------------------
    def _send_failure(self, msg: can.Message, err: Exception) -> CanLinkError:
        aid = msg.arbitration_id
        node: int | None
        if aid == f.COB_NMT:
            what, node = "NMT", (msg.data[1] if len(msg.data) > 1 else None) or None
        elif aid == f.COB_SYNC:
            what, node = "SYNC", None
        else:
            what = {f.COB_RPDO1: "RPDO1", f.COB_SDO_RX: "SDO request"}.get(
                aid & 0x780, f"COB-ID 0x{aid:03X}")
            node = aid & 0x7F
        side = next((s for s, dr in self._drives.items() if dr.node_id == node), None)
        who = f" to drive {side} (node {node})" if side is not None else (
            f" to node {node}" if node is not None else "")
        why = " ".join(str(err).split())
        cause = FaultCause(FaultKind.CAN_SEND_FAILED, subject=str(side or "bus"),
                           detail=f"{what}{who}: {why}")
        return CanLinkError(f"CAN send of {what}{who} (COB-ID 0x{aid:03X}) failed: {why}",
                            cause=cause)

    def _sync_due(self, now_ns: int) -> list[Frame]:
        if not self._csv:
            return []
        nxt = self._next_sync_ns
        if nxt is not None and now_ns < nxt:
            return []
        self._next_sync_ns = (now_ns if nxt is None or nxt + self._sync_ns <= now_ns
                              else nxt) + self._sync_ns
        return [f.sync_frame()]

    def command(self, left_wheel_radps: float, right_wheel_radps: float, now_ns: int) -> None:
        """Send both RPDO1 (and the SYNC when due) as one batch: each to a drive this
        master started (NMT start sent), none before.

        During start-up the start sequence already sent this tick's RPDO1 (it carries
        the controlword steps); a second call at the same time sends nothing.

        Raises:
            ValueError: a setpoint is not representable (nothing is sent).
            CanLinkError: a frame could not be sent.
        """
        left, right = self._left, self._right
        ul = self._units(left, left_wheel_radps)
        ur = self._units(right, right_wheel_radps)
        if self._rpdo_sent_ns == now_ns and (self._result is None or not self._result.ready):
            return
        ml, mr = self._vel_frames[DriveSide.LEFT], self._vel_frames[DriveSide.RIGHT]
        codec, n, icw, iv = self._rpdo_codec, self._n_rpdo, self._i_cw, self._i_v
        vals = [0] * n
        vals[icw], vals[iv] = left.cw, ul
        codec.pack_into(ml.data, 0, *vals)
        vals[icw], vals[iv] = right.cw, ur
        codec.pack_into(mr.data, 0, *vals)
        self._rpdo_sent_ns = now_ns
        frames: Sequence[Frame] = (ml, mr)
        if not (left.startup.started and right.startup.started):
            frames = [m for m, dr in ((ml, left), (mr, right)) if dr.startup.started]
        if self._csv:
            self.send_batch([*frames, *self._sync_due(now_ns)], now_ns)
        elif frames:
            self.send_batch(frames, now_ns)

    # Receive -------------------------------------------------------------------------
    def poll(self, now_ns: int) -> None:
        """Drain received frames (:meth:`DriveProtocol.poll`), then, after a stop, keep
        each started drive's RPDO alive (:mod:`.stop`). Never raises."""
        DriveProtocol.poll(self, now_ns)
        if self._keep:
            self._keep_alive(now_ns)

    def _handle_frame(self, msg: can.Message, now_ns: int) -> None:
        """Classify one received frame (not an error frame), update the feedback,
        count it; never raises."""
        c = self.counters
        if msg.is_extended_id or msg.is_fd:
            c.rx_unknown += 1
            return
        aid = msg.arbitration_id
        if msg.is_remote_frame:
            c.rx_remote += 1
            return
        hit = self._rx.get(aid)
        if hit is None:
            if aid in self._tx_ids:
                c.rx_echo += 1
            else:
                c.rx_unknown += 1
            return
        kind, dr = hit
        data = msg.data
        n = len(data)
        if kind == _TPDO1:
            if n != self._t1_len:
                c.rx_bad_length += 1
                return
            vals = self._t1_codec.unpack_from(data)
            dr.sw = sw = vals[self._i_sw]
            dr.power = f.power_state(sw)
            fb = dr.fb
            fb.wheel_radps = vals[self._i_va] / dr.k
            fb.feedback_t_ns = dr.sw_t_ns = now_ns
            dr.refresh()
            c.rx_feedback += 1
        elif kind == _HEARTBEAT:
            if n != 1:
                c.rx_bad_length += 1
                return
            state = data[0]
            if state not in (f.HB_BOOTUP, f.HB_STOPPED, f.HB_OPERATIONAL, f.HB_PRE_OPERATIONAL):
                c.rx_bad_value += 1
                return
            if state != dr.hb_state:
                dr.hb_state = state
                dr.refresh()
            dr.hb_t_ns = dr.fb.heartbeat_t_ns = now_ns
            c.rx_heartbeat += 1
        elif kind == _EMCY:
            if n != 8:
                c.rx_bad_length += 1
                return
            code, register, _extra = f.emcy_fields(data)
            dr.emcy = None if code == 0 else FaultCause(
                FaultKind.DRIVE_EMERGENCY, dr.side.value, value=float(code),
                detail=f"{f.emcy_text(code)}, error register 0x{register:02X}")
            dr.refresh()
            c.rx_emergency += 1
        elif kind == _TPDO2:
            t2 = self._t2_codec
            if t2 is None:
                c.rx_unknown += 1
                return
            if n != t2.size:
                c.rx_bad_length += 1
                return
            if self._i_pos is not None:
                dr.position = t2.unpack_from(data)[self._i_pos]
            c.rx_feedback += 1
        else:  # _SDO
            if n != 8:
                c.rx_bad_length += 1
                return
            c.rx_sdo += 1
            self._queued += dr.startup.on_sdo_reply(data, now_ns)


__all__ = ["Cia402Counters", "Cia402Drives"]
