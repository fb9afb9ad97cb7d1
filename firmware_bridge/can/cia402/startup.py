"""The CiA 402 start-up of both drives as a non-blocking state machine.

Per drive: its configuration over SDO (:mod:`.configure`: NMT pre-operational,
the SDO transfers, NMT start), then the power state machine through the
controlword (Switch on disabled → Ready to switch on → Switched on → Operation
enabled; Fault → fault reset). No RPDO goes to a drive before its NMT start. An SDO
abort, a mode display 6061h or an identity 1018h other than expected ends the
start-up of that drive at once with a typed cause (and one log line).

canopen's own SDO client blocks until the server answers (it waits on a queue
filled by its Notifier thread), which a 500 Hz tick cannot do: the requests
here are built as frames and the replies read by
:meth:`~firmware_bridge.can.cia402.configure.DriveStartup.on_sdo_reply` from
the protocol's poll.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.configure import Phase
from firmware_bridge.can.drive_state import DriveSide, StartupPhase, StartupStatus
from firmware_bridge.can.frame import Frame
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultCause, FaultKind

if TYPE_CHECKING:
    from firmware_bridge.can.cia402.feedback import DriveState

log = logging.getLogger("firmware_bridge.can.cia402")
_IN_PROGRESS = StartupStatus(StartupPhase.IN_PROGRESS)
_READY = StartupStatus(StartupPhase.READY)
_OE = f.PowerState.OPERATION_ENABLED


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
    _keep: dict[DriveState, int]
    _timeout_ns: int
    startup_timeout_s: float

    if TYPE_CHECKING:  # provided by the protocol class
        def poll(self, now_ns: int) -> None: ...

        def send_batch(self, frames: Sequence[Frame], now_ns: int) -> None: ...

        def _rpdo(self, dr: DriveState, controlword: int, target: int) -> Frame: ...

        def _sync_due(self, now_ns: int) -> list[Frame]: ...

        def reset_startup(self, timeout_s: float | None = None) -> None: ...

    def _reset_startup(self) -> None:
        """Forget the start-up progress (``DriveProtocol.reset_startup``)."""
        self._timeout_ns = round(self.startup_timeout_s * 1e9)
        self._t0_ns = None
        self._result = None
        self._queued.clear()
        self._keep.clear()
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
            self._keep.clear()    # a stop's keep-alive ends where a new start-up begins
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
        if powering:   # RPDOs only to drives this master started (NMT start sent)
            out += [self._rpdo(dr, dr.cw, 0) for dr in self._drives.values()
                    if dr.startup.started]
            self._rpdo_sent_ns = now_ns
        out += self._sync_due(now_ns) if powering else []
        try:
            if out:
                self.send_batch(out, now_ns)
        except CanLinkError:
            self.reset_startup(self.startup_timeout_s)   # the next step starts over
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
        within = f"within {self.startup_timeout_s} s"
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
        """FAILED naming each drive; the cause is the first drive's, typed where its
        configuration said why (an abort, a mode, an identity)."""
        texts = [f"{dr.who()}: {self._why(dr)}" for dr in drives]
        first = drives[0]
        st = first.startup
        typed = st.phase is Phase.FAILED
        cause = FaultCause(st.kind if typed else FaultKind.DRIVE_STARTUP_FAILED,
                           first.side.value, value=st.value if typed else None,
                           bound=st.bound if typed else None,
                           detail=f"node {first.node_id}: {self._why(first)}")
        message = "; ".join(texts)
        log.error("drive start-up failed: %s", message)
        return StartupStatus(StartupPhase.FAILED, message, cause)


__all__ = ["Cia402StartupMixin"]
