"""CAN frame statistics collected during a run: time, id and bits of every frame.

A :class:`FrameStats` is a frame tap (called with each frame the controller's
drive protocol sends or receives, after its timestamp is set to run time), so
the trace can draw bus load and frames per id without reading the CAN log
back. Bits per frame use worst-case bit stuffing
(:func:`firmware_bridge.can.busload.frame_bits`, re-exported here).
"""

from __future__ import annotations

from array import array

import can
import numpy as np

from firmware_bridge.can.busload import frame_bits

_DLC_SHIFT, _EXT_BIT, _RTR_BIT, _ERR_BIT = 32, 1 << 40, 1 << 41, 1 << 42
_ID_MASK = (1 << 32) - 1


class FrameStats:
    """Collects ``t_s`` (s, run time), arbitration id and wire bits of each frame.

    Error frames are not counted. Per frame only the time and one packed integer
    (id, DLC and the extended/remote/error flags) are stored, about 16 bytes;
    the bits are worked out for all frames at once in :meth:`arrays`.
    """

    def __init__(self) -> None:
        self._t = array("d")
        self._key = array("q")
        # bound appends: called for every frame (the arrays are never replaced)
        self._t_append = self._t.append
        self._key_append = self._key.append

    def __call__(self, msg: can.Message) -> None:
        self._t_append(msg.timestamp)
        self._key_append(msg.arbitration_id | msg.dlc << _DLC_SHIFT
                         | (_EXT_BIT if msg.is_extended_id else 0)
                         | (_RTR_BIT if msg.is_remote_frame else 0)
                         | (_ERR_BIT if msg.is_error_frame else 0))

    def __len__(self) -> int:
        return int(np.count_nonzero((np.frombuffer(self._key, dtype=np.int64) & _ERR_BIT) == 0))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t_s float64, arbitration ids int64, bits int64), one entry a frame:
        :func:`frame_bits` for each, error frames left out."""
        key = np.frombuffer(self._key, dtype=np.int64)
        keep = (key & _ERR_BIT) == 0
        key = key[keep]
        t = np.frombuffer(self._t, dtype=np.float64)[keep].copy()
        ids = key & _ID_MASK
        ext = (key & _EXT_BIT) != 0
        n = np.where((key & _RTR_BIT) != 0, 0, np.minimum((key >> _DLC_SHIFT) & 0xFF, 8))
        bits = np.where(ext, 67 + 8 * n + (54 + 8 * n - 1) // 4, 47 + 8 * n + (34 + 8 * n - 1) // 4)
        return t, ids, bits.astype(np.int64)


__all__ = ["FrameStats", "frame_bits"]
