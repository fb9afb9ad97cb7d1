"""The CAN frame type every frame we send is built as: a :class:`can.Message`
whose deep copy is cheap.

python-can's ``virtual`` bus (and the ``udp_multicast`` loopback) deep-copies
every sent frame once per receiving bus. :meth:`can.Message.__deepcopy__`
copies its ``bytearray`` payload through :func:`copy.deepcopy`, i.e. through
the pickle reduce protocol, which is most of the ~7 µs a frame costs on
``virtual``. :class:`Frame` copies the payload with ``bytearray(data)``
instead: the copy has the same fields and shares nothing mutable with the
original, exactly what ``Message.__deepcopy__`` guarantees, at about half the
per-frame cost. Nothing else changes: a ``Frame`` is a ``can.Message`` for
every bus, writer and reader, and the bus itself is python-can's, unmodified.
On SocketCAN no copy is made at all; the type is harmless there.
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
        channel = self.channel
        return Frame(
            timestamp=self.timestamp,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended_id,
            is_remote_frame=self.is_remote_frame,
            is_error_frame=self.is_error_frame,
            channel=channel if type(channel) in _ATOMIC else deepcopy(channel, memo),
            dlc=self.dlc,
            data=bytearray(self.data),
            is_fd=self.is_fd,
            is_rx=self.is_rx,
            bitrate_switch=self.bitrate_switch,
            error_state_indicator=self.error_state_indicator,
        )


__all__ = ["Frame"]
