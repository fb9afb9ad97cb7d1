"""Frames on the ids a controller sends on: its own echoes, and foreign ones.

:class:`EchoMemory` keeps, per id, the data of the latest frames sent (at most
:data:`ECHO_MEMORY_FRAMES`) so that a backend that hands a sender its frames back
unmarked (``udp_multicast``) is not taken for another node; :class:`ForeignFrame` is
a frame on such an id that this controller did not send, with the typed cause the
controller latches. Used by :class:`firmware_bridge.can.protocol.DriveProtocol`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from firmware_bridge.faults import FaultCause, FaultKind

#: how many of its latest frames per id a protocol remembers to recognise their echoes
#: (a backend that loops a sender's frames back delivers them by the next poll)
ECHO_MEMORY_FRAMES = 16


@dataclass(frozen=True, slots=True)
class ForeignFrame:
    """A frame received on one of our host-to-drive ids that we did not send: its
    arbitration id, its data and when it was received (ns of run time)."""

    arbitration_id: int
    data: bytes
    t_ns: int
    #: the cause it is: a foreign command, or another controller's status frame
    kind: FaultKind = FaultKind.CAN_FOREIGN_COMMAND

    def cause(self) -> FaultCause:
        """The typed cause the controller latches (:attr:`kind`; value: the id; the
        detail names the id, the data and the time)."""
        return FaultCause(self.kind, "bus", float(self.arbitration_id),
                          None, "id", f"id 0x{self.arbitration_id:03X} data "
                          f"{self.data.hex() or '-'} at t = {self.t_ns / 1e9:.6f} s, not sent "
                          "by this controller")




@dataclass(slots=True)
class EchoMemory:
    """Per id, the data of the latest frames sent; per watched id, the cause a foreign
    frame on it is (``CAN_FOREIGN_COMMAND`` unless set)."""

    sent: dict[int, deque[bytes]] = field(default_factory=dict)
    kinds: dict[int, FaultKind] = field(default_factory=dict)

    def note(self, aid: int, data: bytes | bytearray) -> None:
        """A frame sent on ``aid``."""
        q = self.sent.get(aid)
        if q is None:
            q = self.sent[aid] = deque(maxlen=ECHO_MEMORY_FRAMES)
        q.append(bytes(data))

    def take(self, aid: int, data: bytes | bytearray) -> bool:
        """Whether ``data`` on ``aid`` is the echo of one of the latest frames sent (that
        one, and any older not echoed, are forgotten: echoes come back in order)."""
        q = self.sent.get(aid)
        if not q:
            return False
        raw = bytes(data)
        if raw not in q:
            return False
        while q.popleft() != raw:
            pass
        return True

    def foreign(self, aid: int, data: bytes | bytearray, t_ns: int) -> ForeignFrame:
        """The record of a foreign frame received at ``t_ns`` (ns)."""
        return ForeignFrame(aid, bytes(data), t_ns,
                            self.kinds.get(aid, FaultKind.CAN_FOREIGN_COMMAND))


__all__ = ["ECHO_MEMORY_FRAMES", "EchoMemory", "ForeignFrame"]
