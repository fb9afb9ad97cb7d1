"""Per-drive state of the CiA 402 protocol and its protocol-neutral feedback.

:class:`DriveState` keeps what the drive last said (power state from the
statusword, NMT state from the heartbeat, the active EMCY) and turns it into the
neutral :class:`~firmware_bridge.can.protocol.DriveFeedback` (``refresh``).
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.configure import DriveStartup
from firmware_bridge.can.drive_state import DriveFeedback, DriveSide, LinkCounters
from firmware_bridge.faults import FaultCause

_OE = f.PowerState.OPERATION_ENABLED
_FAULTY = (f.PowerState.FAULT, f.PowerState.FAULT_REACTION_ACTIVE)


@dataclass(slots=True)
class Cia402Counters(LinkCounters):
    """:class:`LinkCounters` (TPDOs count as ``rx_feedback``, EMCY as
    ``rx_emergency``) plus the class CANopen adds: SDO replies."""

    rx_sdo: int = 0          # SDO replies of our drives

    def rx_classified(self) -> int:
        return LinkCounters.rx_classified(self) + self.rx_sdo


class DriveState:
    """Per-drive state: the feedback record and what decoding it needs."""

    __slots__ = (
        "cw",
        "emcy",
        "fb",
        "hb_state",
        "hb_t_ns",
        "k",
        "node_id",
        "position",
        "power",
        "side",
        "started_ns",
        "startup",
        "stop_logged",
        "sw",
        "sw_t_ns",
    )

    def __init__(self, side: DriveSide, node_id: int, k: float, startup: DriveStartup) -> None:
        self.side, self.node_id, self.k, self.startup = side, node_id, k, startup
        self.fb = DriveFeedback(node_id=node_id)
        self.cw = int(f.Controlword.DISABLE_VOLTAGE)
        self.power: f.PowerState | None = None
        self.sw: int | None = None          # the last statusword 6041h
        self.stop_logged = False            # the statusword after a stop was logged
        self.hb_state: int | None = None
        self.emcy: FaultCause | None = None
        self.position = 0
        self.started_ns: int | None = None  # when NMT start was sent
        self.sw_t_ns: int | None = None     # when the last statusword arrived
        self.hb_t_ns: int | None = None

    def who(self) -> str:
        return f"drive {self.side} (node {self.node_id})"

    def refresh(self) -> None:
        """Neutral feedback from the power state, the NMT state and the EMCY."""
        fb, emcy = self.fb, self.emcy
        # a heartbeat saying anything but OPERATIONAL means the drive ignores its RPDOs
        nmt_ok = self.hb_state is None or self.hb_state == f.HB_OPERATIONAL
        fb.running = self.power is _OE and emcy is None and nmt_ok
        fb.faulted = self.power in _FAULTY or emcy is not None
        if emcy is not None:
            fb.error_code = int(emcy.value or 0)
            fb.error_name = emcy.detail
        elif fb.faulted:
            fb.error_code, fb.error_name = 0, "Fault"
        else:
            fb.error_code, fb.error_name = 0, ""


__all__ = ["Cia402Counters", "DriveState"]
