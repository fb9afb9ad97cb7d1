"""One CiA 402 drive's configuration at start-up, as a non-blocking state machine.

NMT pre-operational, then one expedited SDO transfer at a time: the identity 1018h
read back when the vehicle file gives one, the downloads (heartbeat producer time
1017h, mode of operation 6060h, RPDO1 and TPDO1/2 communication and mapping
parameters, each disabled while it is remapped), then the modes of operation
display 6061h read back, then NMT start. A value read back that is not the expected
one ends it with a typed reason (``DRIVE_IDENTITY_MISMATCH``,
``DRIVE_MODE_MISMATCH``: the drive is never enabled), an SDO abort with
``DRIVE_SDO_ABORT`` (the abort code and the object), an unexpected reply with
``DRIVE_STARTUP_FAILED``; a request not answered within ``drive.sdo_timeout_s`` is
sent again. Values are encoded and decoded by canopen's object dictionary from the
EDS; the replies come from the protocol's poll (:meth:`DriveStartup.on_sdo_reply`).
The power state machine that follows is :mod:`firmware_bridge.can.cia402.startup`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import canopen
from canopen.profiles.p402 import OperationMode

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.od import DriveModel, PdoLayout, od_variable
from firmware_bridge.faults import FaultKind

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


@dataclass(frozen=True, slots=True)
class SdoRead:
    """One object read back at start-up, the value it must have, and the fault kind
    when it has another (:meth:`text` puts a value into words for the reason)."""

    index: int
    sub: int
    what: str
    expected: int
    kind: FaultKind
    var: canopen.objectdictionary.ODVariable

    def text(self, value: int) -> str:
        if self.index == 0x6061:
            return f"{value} ({OperationMode.CODE2NAME.get(value, 'unknown').lower()})"
        return f"0x{value:08X}"


Step = SdoWrite | SdoRead


def _write(od: canopen.ObjectDictionary, index: int, sub: int, value: int,
           what: str) -> SdoWrite:
    var = od_variable(od, index, sub)
    return SdoWrite(index, sub, var.encode_raw(value), what)


def _read(od: canopen.ObjectDictionary, index: int, sub: int, what: str, expected: int,
          kind: FaultKind) -> SdoRead:
    return SdoRead(index, sub, what, expected, kind, od_variable(od, index, sub))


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


def config_steps(drive: Cia402DriveConfig, model: DriveModel, node_id: int,
                 od: canopen.ObjectDictionary) -> list[Step]:
    """The SDO transfers that configure and check one drive, in order."""
    csv = drive.mode_of_operation == "cyclic_sync_velocity"
    trans = TRANS_SYNC_EVERY if csv else TRANS_ASYNC_EVENT
    # cyclic sync: TPDOs on every n-th SYNC (transmission type n), no event timer
    t_trans = (round(drive.feedback_period_s / (drive.sync_period_s or 1.0)) if csv
               else TRANS_ASYNC_EVENT)
    hb_ms = round(drive.heartbeat_period_s * 1000)
    fb_ms = 0 if csv else round(drive.feedback_period_s * 1000)
    steps: list[Step] = []
    ident = drive.identity
    if ident is not None:
        k = FaultKind.DRIVE_IDENTITY_MISMATCH
        steps += [_read(od, 0x1018, 1, "vendor-ID", ident.vendor_id, k),
                  _read(od, 0x1018, 2, "product code", ident.product_code, k)]
        if ident.revision_number is not None:
            steps.append(_read(od, 0x1018, 3, "revision number", ident.revision_number, k))
    mode = MODE_CODE[drive.mode_of_operation]
    steps += [_write(od, 0x1017, 0, hb_ms, "producer heartbeat time"),
              _write(od, 0x6060, 0, mode, "mode of operation")]
    # RPDO1's event timer is the drive's deadline for commands (its command watchdog)
    steps += _pdo_writes(od, 0x1400, 0x1600, f.COB_RPDO1 + node_id, model.rpdo1,
                         trans, round(drive.command_watchdog_s * 1000), "RPDO1")
    steps += _pdo_writes(od, 0x1800, 0x1A00, f.COB_TPDO1 + node_id, model.tpdo1, t_trans,
                         fb_ms, "TPDO1")
    if 0x1801 in od:
        steps += _pdo_writes(od, 0x1801, 0x1A01, f.COB_TPDO2 + node_id, model.tpdo2, t_trans,
                             fb_ms, "TPDO2")
    # the last word before NMT start: is the drive in the mode it was set to?
    steps.append(_read(od, 0x6061, 0, "modes of operation display", mode,
                       FaultKind.DRIVE_MODE_MISMATCH))
    return steps


class DriveStartup:
    """The start-up of one drive; the protocol feeds it replies and asks it for frames.

    ``started``: this master sent the drive NMT start and no NMT command since (it
    may send the drive PDOs); ``kind``, ``value``, ``bound``: the typed reason of a
    FAILED start-up (with ``reason`` in words).
    """

    __slots__ = ("_i", "_sdo_timeout_ns", "_sent_ns", "_steps", "bound", "kind", "node_id",
                 "phase", "reason", "started", "value")

    def __init__(self, node_id: int, steps: list[Step], sdo_timeout_s: float) -> None:
        self.node_id = node_id
        self._steps = steps
        self._sdo_timeout_ns = round(sdo_timeout_s * 1e9)
        self.started = False
        self.phase = Phase.IDLE
        self.reason = ""
        self._i = 0
        self._sent_ns: int | None = None
        self.kind = FaultKind.DRIVE_STARTUP_FAILED
        self.value: float | None = None
        self.bound: float | None = None

    def reset(self) -> None:
        """Forget the progress (not whether the drive was started: it still is)."""
        self.phase, self.reason, self._i, self._sent_ns = Phase.IDLE, "", 0, None
        self.kind, self.value, self.bound = FaultKind.DRIVE_STARTUP_FAILED, None, None

    def rebase_time(self, offset_ns: int) -> None:
        """The pending request's send time becomes ``t - offset_ns``."""
        if self._sent_ns is not None:
            self._sent_ns -= offset_ns

    @property
    def pending(self) -> Step | None:
        """The SDO transfer waiting for its reply, if any."""
        if self.phase is Phase.CONFIGURING and self._i < len(self._steps):
            return self._steps[self._i]
        return None

    def frames(self, now_ns: int) -> list[f.Frame]:
        """What to send now (may be none)."""
        if self.phase is Phase.IDLE:
            self.phase = Phase.CONFIGURING
            self.started = False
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
        if isinstance(w, SdoRead):
            return [f.sdo_upload(self.node_id, w.index, w.sub)]
        return [f.sdo_download(self.node_id, w.index, w.sub, w.data)]

    def _start(self) -> list[f.Frame]:
        self.phase = Phase.STARTING
        self.started = True
        self._sent_ns = None
        return [f.nmt_frame(f.NMT_START, self.node_id)]

    def _fail(self, kind: FaultKind, reason: str, value: float | None = None,
              bound: float | None = None) -> list[f.Frame]:
        self.phase, self.kind, self.reason = Phase.FAILED, kind, reason
        self.value, self.bound = value, bound
        return []

    def on_sdo_reply(self, data: bytes | bytearray, now_ns: int) -> list[f.Frame]:
        """A reply from this node's SDO server; returns the next frames to send."""
        w = self.pending
        if w is None or len(data) != 8:
            return []
        cs, index, sub, abort = f.sdo_reply(data)
        if (index, sub) != (w.index, w.sub):
            return []  # a late reply to an earlier request
        where = f"{w.index:04X}h:{w.sub:02X} ({w.what})"
        read = isinstance(w, SdoRead)
        if abort is not None:
            return self._fail(FaultKind.DRIVE_SDO_ABORT, f"SDO abort {'reading' if read else 'writing'} "
                              f"{where}: {f.abort_text(abort)}", float(abort))
        if isinstance(w, SdoRead):
            raw = f.sdo_expedited_data(data)
            try:
                value = None if raw is None else int(w.var.decode_raw(raw))
            except Exception:  # noqa: BLE001 - struct.error, ValueError: a reply of another size
                value = None
            if value is None:
                return self._fail(FaultKind.DRIVE_STARTUP_FAILED, f"unexpected SDO reply "
                                  f"{bytes(data).hex()} reading {where}")
            if value != w.expected:
                return self._fail(w.kind, f"{where} = {w.text(value)}, expected "
                                  f"{w.text(w.expected)}: not enabled", value, w.expected)
        elif cs != f.SDO_DOWNLOAD_RESPONSE:
            return self._fail(FaultKind.DRIVE_STARTUP_FAILED, f"unexpected SDO reply "
                              f"{bytes(data).hex()} writing {where}")
        self._i += 1
        return self._request(now_ns)


__all__ = ["MODE_CODE", "DriveStartup", "Phase", "SdoRead", "SdoWrite", "Step", "config_steps"]
