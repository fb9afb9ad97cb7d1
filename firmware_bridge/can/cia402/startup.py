"""The CiA 402 start-up of one drive as a non-blocking state machine.

NMT pre-operational, then one expedited SDO download at a time (heartbeat
producer time 1017h, mode of operation 6060h, RPDO1 and TPDO1/2 communication
and mapping parameters, each disabled while it is remapped), then NMT start,
then the power state machine through the controlword (Switch on disabled →
Ready to switch on → Switched on → Operation enabled; Fault → fault reset). An
SDO abort ends the start-up of that drive with a named cause; a request not
answered within ``drive.sdo_timeout_s`` is sent again.

canopen's own SDO client blocks until the server answers (it waits on a queue
filled by its Notifier thread), which a 500 Hz tick cannot do: the requests
here are built as frames (values encoded by canopen's object dictionary from
the EDS) and the replies read by :meth:`DriveStartup.on_sdo_reply` from the
protocol's poll.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import canopen

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.od import DriveModel, PdoLayout, od_variable
from firmware_bridge.can.frame import Frame
from firmware_bridge.can.protocol import DriveSide, StartupPhase, StartupStatus
from firmware_bridge.config import Cia402DriveConfig
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultCause, FaultKind

if TYPE_CHECKING:
    from firmware_bridge.can.cia402.feedback import DriveState

_IN_PROGRESS = StartupStatus(StartupPhase.IN_PROGRESS)
_READY = StartupStatus(StartupPhase.READY)
_OE = f.PowerState.OPERATION_ENABLED

MODE_CODE = {"profile_velocity": 3, "cyclic_sync_velocity": 9}
_PDO_DISABLED = 0x8000_0000
TRANS_ASYNC_EVENT = 0xFF   # event-driven (device profile), sent on the event timer
TRANS_SYNC_EVERY = 0x01    # cyclic synchronous, every SYNC


class Phase(Enum):
    IDLE = "idle"
    CONFIGURING = "configuring"
    STARTING = "starting"          # NMT start sent, power state machine running
    UP = "up"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class SdoWrite:
    """One object written at start-up: (index, sub) and its encoded bytes."""

    index: int
    sub: int
    data: bytes
    what: str


def _write(od: canopen.ObjectDictionary, index: int, sub: int, value: int,
           what: str) -> SdoWrite:
    var = od_variable(od, index, sub)
    return SdoWrite(index, sub, var.encode_raw(value), what)


def _pdo_writes(od: canopen.ObjectDictionary, comm: int, mapping: int, cob_id: int,
                layout: PdoLayout | None, trans_type: int, event_ms: int,
                what: str) -> list[SdoWrite]:
    if layout is None:
        return [_write(od, comm, 1, _PDO_DISABLED | cob_id, f"{what} disabled")]
    w = [_write(od, comm, 1, _PDO_DISABLED | cob_id, f"{what} COB-ID (disabled)"),
         _write(od, mapping, 0, 0, f"{what} mapping count 0")]
    w += [_write(od, mapping, i, v, f"{what} mapping {i}")
          for i, v in enumerate(layout.mapping_values(), start=1)]
    w += [_write(od, mapping, 0, len(layout.entries), f"{what} mapping count"),
          _write(od, comm, 2, trans_type, f"{what} transmission type"),
          _write(od, comm, 5, event_ms, f"{what} event timer"),
          _write(od, comm, 1, cob_id, f"{what} COB-ID (enabled)")]
    return w


def config_writes(drive: Cia402DriveConfig, model: DriveModel, node_id: int,
                  od: canopen.ObjectDictionary) -> list[SdoWrite]:
    """The SDO downloads that configure one drive, in order."""
    csv = drive.mode_of_operation == "cyclic_sync_velocity"
    trans = TRANS_SYNC_EVERY if csv else TRANS_ASYNC_EVENT
    # cyclic sync: TPDOs on every n-th SYNC (transmission type n), no event timer
    t_trans = (round(drive.feedback_period_s / (drive.sync_period_s or 1.0)) if csv
               else TRANS_ASYNC_EVENT)
    hb_ms = round(drive.heartbeat_period_s * 1000)
    fb_ms = 0 if csv else round(drive.feedback_period_s * 1000)
    writes = [_write(od, 0x1017, 0, hb_ms, "producer heartbeat time"),
              _write(od, 0x6060, 0, MODE_CODE[drive.mode_of_operation], "mode of operation")]
    # RPDO1's event timer is the drive's deadline for commands (its command watchdog)
    writes += _pdo_writes(od, 0x1400, 0x1600, f.COB_RPDO1 + node_id, model.rpdo1,
                          trans, round(drive.command_watchdog_s * 1000), "RPDO1")
    writes += _pdo_writes(od, 0x1800, 0x1A00, f.COB_TPDO1 + node_id, model.tpdo1, t_trans,
                          fb_ms, "TPDO1")
    if 0x1801 in od:
        writes += _pdo_writes(od, 0x1801, 0x1A01, f.COB_TPDO2 + node_id, model.tpdo2, t_trans,
                              fb_ms, "TPDO2")
    return writes


class DriveStartup:
    """The start-up of one drive; the protocol feeds it replies and asks it for frames."""

    __slots__ = ("_i", "_sdo_timeout_ns", "_sent_ns", "_writes", "node_id", "phase", "reason")

    def __init__(self, node_id: int, writes: list[SdoWrite], sdo_timeout_s: float) -> None:
        self.node_id = node_id
        self._writes = writes
        self._sdo_timeout_ns = round(sdo_timeout_s * 1e9)
        self.phase = Phase.IDLE
        self.reason = ""
        self._i = 0
        self._sent_ns: int | None = None

    def reset(self) -> None:
        self.phase, self.reason, self._i, self._sent_ns = Phase.IDLE, "", 0, None

    def rebase_time(self, offset_ns: int) -> None:
        """The pending request's send time becomes ``t - offset_ns``."""
        if self._sent_ns is not None:
            self._sent_ns -= offset_ns

    @property
    def pending(self) -> SdoWrite | None:
        """The SDO write waiting for its reply, if any."""
        if self.phase is Phase.CONFIGURING and self._i < len(self._writes):
            return self._writes[self._i]
        return None

    def frames(self, now_ns: int) -> list[f.Frame]:
        """What to send now (may be none)."""
        if self.phase is Phase.IDLE:
            self.phase = Phase.CONFIGURING
            out = [f.nmt_frame(f.NMT_PRE_OPERATIONAL, self.node_id)]
            return out + self._request(now_ns)
        if self.phase is Phase.CONFIGURING and self._sent_ns is not None and (
                now_ns - self._sent_ns >= self._sdo_timeout_ns):
            return self._request(now_ns)  # no reply: ask again
        return []

    def _request(self, now_ns: int) -> list[f.Frame]:
        w = self.pending
        if w is None:
            return self._start()
        self._sent_ns = now_ns
        return [f.sdo_download(self.node_id, w.index, w.sub, w.data)]

    def _start(self) -> list[f.Frame]:
        self.phase = Phase.STARTING
        self._sent_ns = None
        return [f.nmt_frame(f.NMT_START, self.node_id)]

    def on_sdo_reply(self, data: bytes | bytearray, now_ns: int) -> list[f.Frame]:
        """A reply from this node's SDO server; returns the next frames to send."""
        w = self.pending
        if w is None or len(data) != 8:
            return []
        cs, index, sub, abort = f.sdo_reply(data)
        if (index, sub) != (w.index, w.sub):
            return []  # a late reply to an earlier request
        if abort is not None:
            self.phase = Phase.FAILED
            self.reason = (f"SDO abort writing {w.index:04X}h:{w.sub:02X} ({w.what}): "
                           f"{f.abort_text(abort)}")
            return []
        if cs != f.SDO_DOWNLOAD_RESPONSE:
            return []
        self._i += 1
        return self._request(now_ns)


class Cia402StartupMixin:
    """The start-up of both drives, mixed into
    :class:`~firmware_bridge.can.cia402.protocol.Cia402Drives` (which provides the
    attributes and methods declared here)."""

    _drives: dict[DriveSide, DriveState]
    _queued: list[Frame]
    _t0_ns: int | None
    _result: StartupStatus | None
    _next_sync_ns: int | None
    _rpdo_sent_ns: int | None
    _timeout_ns: int
    _cfg: Cia402DriveConfig

    if TYPE_CHECKING:  # provided by the protocol class
        def poll(self, now_ns: int) -> None: ...

        def send_batch(self, frames: Sequence[Frame], now_ns: int) -> None: ...

        def _rpdo(self, dr: DriveState, controlword: int, target: int) -> Frame: ...

        def _sync_due(self, now_ns: int) -> list[Frame]: ...

    def reset_startup(self) -> None:
        self._t0_ns = None
        self._result = None
        self._queued.clear()
        self._next_sync_ns = None
        for dr in self._drives.values():
            dr.startup.reset()
            dr.cw = int(f.Controlword.DISABLE_VOLTAGE)
            dr.started_ns = None

    def startup_step(self, now_ns: int) -> StartupStatus:
        """One non-blocking step of the start-up of both drives (see :mod:`.startup`).

        READY once both drives report Operation enabled (a statusword and an
        OPERATIONAL heartbeat received after their NMT start) with no EMCY. FAILED at
        once on an SDO abort, else after ``drive.startup_timeout_s``, naming each
        drive that did not come up and why; the result is kept until
        :meth:`reset_startup` (or :meth:`stop`).

        Raises:
            CanLinkError: a start-up frame could not be sent.
        """
        if self._result is not None:
            return self._result
        self.poll(now_ns)
        if self._t0_ns is None:
            self._t0_ns = now_ns
            for dr in self._drives.values():
                dr.emcy = None
                dr.power = None
                dr.refresh()
        out = self._queued
        self._queued = []
        for dr in self._drives.values():
            out += dr.startup.frames(now_ns)
            if dr.startup.phase is Phase.STARTING and dr.started_ns is None:
                dr.started_ns = now_ns
        powering = [dr for dr in self._drives.values() if dr.startup.phase is Phase.STARTING]
        for dr in powering:
            fresh = dr.sw_t_ns is not None and dr.sw_t_ns > (dr.started_ns or 0)
            nxt = f.next_controlword(dr.power if fresh else f.PowerState.SWITCH_ON_DISABLED)
            if nxt == f.Controlword.FAULT_RESET and dr.cw == f.Controlword.FAULT_RESET:
                nxt = f.Controlword.DISABLE_VOLTAGE  # bit 7 low again: the next edge resets
            dr.cw = int(nxt)
            if (fresh and dr.power is _OE and dr.emcy is None and dr.hb_t_ns is not None
                    and dr.hb_t_ns > (dr.started_ns or 0) and dr.hb_state == f.HB_OPERATIONAL):
                dr.startup.phase = Phase.UP
                dr.cw = int(f.Controlword.ENABLE_OPERATION)
        if powering:
            out += [self._rpdo(dr, dr.cw, 0) for dr in self._drives.values()]
            self._rpdo_sent_ns = now_ns
        out += self._sync_due(now_ns) if powering else []
        try:
            if out:
                self.send_batch(out, now_ns)
        except CanLinkError:
            self.reset_startup()
            raise
        drives = list(self._drives.values())
        failed = [dr for dr in drives if dr.startup.phase is Phase.FAILED]
        if not failed and all(dr.startup.phase is Phase.UP for dr in drives):
            self._result = _READY
        elif failed:
            self._result = self._failed(failed, now_ns)
        elif now_ns - self._t0_ns >= self._timeout_ns:
            self._result = self._failed([dr for dr in drives if dr.startup.phase is not Phase.UP],
                                        now_ns)
        else:
            return _IN_PROGRESS
        return self._result

    def _why(self, dr: DriveState) -> str:
        st = dr.startup
        within = f"within {self._cfg.startup_timeout_s} s"
        if st.phase is Phase.FAILED:
            return st.reason
        if dr.emcy is not None:
            return f"{dr.emcy.detail}, not Operation enabled {within}"
        if dr.hb_t_ns is None or dr.hb_t_ns <= (self._t0_ns or 0):
            return f"no heartbeat {within}"
        pend = st.pending
        if pend is not None:
            return f"no SDO reply to {pend.index:04X}h:{pend.sub:02X} ({pend.what}) {within}"
        if dr.hb_state != f.HB_OPERATIONAL:
            return f"NMT {f.nmt_state_name(dr.hb_state or 0)}, not OPERATIONAL {within}"
        state = dr.power.label if dr.power is not None else "no statusword"
        return f"stays in {state}, not Operation enabled {within}"

    def _failed(self, drives: list[DriveState], now_ns: int) -> StartupStatus:
        texts = [f"{dr.who()}: {self._why(dr)}" for dr in drives]
        first = drives[0]
        cause = FaultCause(FaultKind.DRIVE_STARTUP_FAILED, first.side.value,
                           detail=f"node {first.node_id}: {self._why(first)}")
        return StartupStatus(StartupPhase.FAILED, "; ".join(texts), cause)


__all__ = ["MODE_CODE", "Cia402StartupMixin", "DriveStartup", "Phase", "SdoWrite",
           "config_writes"]
