"""One controller per bus: at start-up, listen for another controller first.

Before its drives are started, the program listens on the bus for
``status.peer_listen_ns`` (vehicle file; default 60 ms, three status periods): a frame
on an id this controller sends on (its status frame ``0x7E0``, or a command to its
drives) heard there is another controller's, and the program refuses to start
(:data:`firmware_bridge.program.EXIT_BUS_TAKEN`). Once running, the same frames are
foreign (:meth:`firmware_bridge.can.protocol.DriveProtocol.handle_frame`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import can

from firmware_bridge.can.protocol import ForeignFrame
from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.faults import FaultKind

#: the longest single wait for a frame while listening, s
_POLL_S = 0.005


def listen_for_peers(bus: can.BusABC, own_ids: Iterable[int], listen_ns: int,
                     now_ns: Callable[[], int]) -> ForeignFrame | None:
    """Listen ``listen_ns`` (ns, on the clock ``now_ns``) for a data frame on one of
    ``own_ids`` (11-bit) that is not marked as our own (``is_rx``); the first one (its
    kind: ``CAN_SECOND_CONTROLLER`` for a status frame, else ``CAN_FOREIGN_COMMAND``)
    or None. Other frames are read and dropped (the drives' feedback comes again).
    A failing ``recv`` ends the listening (the start-up that follows reports the bus)."""
    ids = frozenset(own_ids)
    t0 = now_ns()
    end = t0 + listen_ns
    while (t := now_ns()) < end:
        try:
            msg = bus.recv(min(_POLL_S, (end - t) / 1e9))
        except (can.CanError, OSError):
            return None
        if msg is None or msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            continue
        aid = msg.arbitration_id
        if aid in ids and msg.is_rx:
            kind = (FaultKind.CAN_SECOND_CONTROLLER if aid == STATUS_FRAME_ID
                    else FaultKind.CAN_FOREIGN_COMMAND)
            return ForeignFrame(aid, bytes(msg.data), now_ns() - t0, kind)
    return None


__all__ = ["listen_for_peers"]
