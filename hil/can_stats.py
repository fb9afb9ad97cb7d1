"""CAN frame statistics collected during a run: time, id and bits of every frame.

A :class:`FrameStats` is a frame tap (called with each frame the controller's
drive protocol sends or receives, after its timestamp is set to run time), so
the trace can draw bus load and frames per id without reading the CAN log
back. Bits per frame use worst-case bit stuffing (:func:`frame_bits`).
"""

from __future__ import annotations

from array import array

import can
import numpy as np


def frame_bits(dlc: int, *, extended: bool = False, remote: bool = False) -> int:
    """Bits on the wire of one classic CAN frame with worst-case bit stuffing.

    Standard frames: ``47 + 8·n + floor((34 + 8·n − 1) / 4)``; extended frames:
    ``67 + 8·n + floor((54 + 8·n − 1) / 4)``, n data bytes (0 for remote frames).
    """
    n = 0 if remote else min(dlc, 8)
    if extended:
        return 67 + 8 * n + (54 + 8 * n - 1) // 4
    return 47 + 8 * n + (34 + 8 * n - 1) // 4


_STD_DATA_BITS = tuple(frame_bits(d) for d in range(16))


class FrameStats:
    """Collects ``t_s`` (s, run time), arbitration id and wire bits of each frame.

    Error frames are not counted. Storage is compact (``array``), about 20
    bytes a frame.
    """

    def __init__(self) -> None:
        self._t = array("d")
        self._id = array("q")
        self._bits = array("q")
        # bound appends: called for every frame (the arrays are never replaced)
        self._t_append = self._t.append
        self._id_append = self._id.append
        self._bits_append = self._bits.append

    def __call__(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            return
        self._t_append(msg.timestamp)
        self._id_append(msg.arbitration_id)
        if msg.is_extended_id or msg.is_remote_frame:
            self._bits_append(frame_bits(msg.dlc, extended=msg.is_extended_id,
                                         remote=msg.is_remote_frame))
        else:
            self._bits_append(_STD_DATA_BITS[msg.dlc])

    def __len__(self) -> int:
        return len(self._t)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t_s float64, arbitration ids int64, bits int64), one entry a frame."""
        return (np.frombuffer(self._t, dtype=np.float64).copy(),
                np.frombuffer(self._id, dtype=np.int64).copy(),
                np.frombuffer(self._bits, dtype=np.int64).copy())
