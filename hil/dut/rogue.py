"""A rogue node on the bus: the scenario fault ``rogue_sender``.

It sends its frames (in turn, ``rate_hz`` per second, from ``t_s`` until ``until_s``)
from a python-can bus handle of its own on the rig's bus, so the controller receives
them as any other node's frames, never as its own. Ticked at the start of every motion
tick with the simulated or wall clock's time; a tick sends every frame due since the
last one (a rate above the motion rate sends a burst per tick, as a flood would).
"""

from __future__ import annotations

import can

from firmware_bridge.can.frame import Frame
from hil.scenario.faults import RogueSender

NS_PER_S = 1_000_000_000


class Rogue:
    """The frames of one ``rogue_sender`` fault, sent from ``bus`` (its own handle,
    closed by :meth:`close`). ``sent``: frames handed to the bus."""

    def __init__(self, fault: RogueSender, bus: can.BusABC) -> None:
        self._bus = bus
        self._frames = [Frame(arbitration_id=f.id, is_extended_id=False, data=f.payload)
                        for f in fault.frames]
        self._t0_ns = round(fault.t_s * NS_PER_S)
        self._end_ns = None if fault.until_s is None else round(fault.until_s * NS_PER_S)
        self._period_ns = NS_PER_S / fault.rate_hz
        self.sent = 0
        self.failed = 0
        self._closed = False

    def due(self, t_ns: int) -> int:
        """How many frames are due by ``t_ns`` in all (the first at ``t_s``)."""
        last = t_ns if self._end_ns is None else min(t_ns, self._end_ns - 1)
        if last < self._t0_ns:
            return 0
        return int((last - self._t0_ns) // self._period_ns) + 1

    def tick(self, t_ns: int) -> None:
        """Send the frames due since the last tick (a full bus drops the excess)."""
        if self._closed:
            return
        for k in range(self.sent + self.failed, self.due(t_ns)):
            msg = self._frames[k % len(self._frames)]
            msg.timestamp = t_ns / NS_PER_S
            try:
                self._bus.send(msg)
                self.sent += 1
            except can.CanError:
                self.failed += 1

    def close(self) -> None:
        """Close the rogue's bus handle. Safe twice."""
        if not self._closed:
            self._closed = True
            self._bus.shutdown()


__all__ = ["Rogue"]
