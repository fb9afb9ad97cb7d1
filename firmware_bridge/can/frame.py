"""The CAN frame type every frame we send is built as: a :class:`can.Message`
whose deep copy is cheap.

python-can's ``virtual`` bus deep-copies every sent frame once per receiving
bus. :meth:`can.Message.__deepcopy__` copies its ``bytearray`` payload through
:func:`copy.deepcopy` (the pickle reduce protocol) and rebuilds the message
through ``Message.__init__``: about 5 µs of the ~7 µs a frame costs on
``virtual`` (send + recv, here). :class:`Frame` sets the same fields directly
and copies the payload with ``bytearray(data)``: about 1 µs. The copy has the
same fields and shares nothing mutable with the original, which is what
``Message.__deepcopy__`` guarantees (pinned field by field against it by a
property test). Nothing else changes: a ``Frame`` is a ``can.Message`` for every
bus, writer and reader, and the bus is python-can's, unmodified. Backends that
serialise frames (SocketCAN, udp_multicast) never copy them; there the type
makes no difference.
"""

from __future__ import annotations

from copy import deepcopy
from typing import Any

import can

_ATOMIC = (str, int, type(None))


class Frame(can.Message):
    """A :class:`can.Message` with a cheap, equivalent ``__deepcopy__``."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None) -> Frame:
        # The fields Message.__deepcopy__ passes to Message.__init__, set directly
        # (no keyword parsing): ~0.3 µs instead of ~0.9 µs through __init__.
        c = _new(Frame)
        c.timestamp = self.timestamp
        c.arbitration_id = self.arbitration_id
        c.is_extended_id = self.is_extended_id
        c.is_remote_frame = remote = self.is_remote_frame
        c.is_error_frame = self.is_error_frame
        channel = self.channel
        c.channel = channel if type(channel) in _ATOMIC else deepcopy(channel, memo)
        c.dlc = self.dlc
        c.data = bytearray() if remote else bytearray(self.data)  # as Message.__init__
        c.is_fd = self.is_fd
        c.is_rx = self.is_rx
        c.bitrate_switch = self.bitrate_switch
        c.error_state_indicator = self.error_state_indicator
        return c


_new = object.__new__

__all__ = ["Frame"]
