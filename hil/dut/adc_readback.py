"""What the program read at its ADC, from its debug frames on the bus (``Qolo_AdcDebug``,
:mod:`firmware_bridge.can.adc_debug`; the vehicle file's ``status.adc_debug_period_ns``).

:class:`AdcReadback` is a bus listener: each frame of the debug id is decoded, the
frames of one sample (same ``AdcSeq``, groups 0..⌈n/3⌉−1, sent together) are put back
together, and each complete sample is kept with its receive time. A sample whose
frames did not all arrive (one lost, the next sample's began) is dropped and counted
(``incomplete``). Thread-safe: python-can's notifier calls :meth:`on_message` from its
own thread while the bench reads :meth:`samples_since`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import can

from firmware_bridge.can.adc_debug import (
    ADC_DEBUG_DLC,
    ADC_DEBUG_FRAME_ID,
    decode_adc_debug,
    groups_of,
)


@dataclass(frozen=True)
class ReadSample:
    """One sample as the program read it: receive time (s, the frames' clock) and the
    raw values (mV, vehicle channel order)."""

    t_s: float
    values_mv: tuple[float, ...]


class AdcReadback(can.Listener):
    """The samples of ``n_channels`` channels carried by the debug frames (module docstring)."""

    def __init__(self, n_channels: int) -> None:
        self.n_channels = n_channels
        self._groups = groups_of(n_channels)
        self._lock = threading.Lock()
        self._seq: int | None = None
        self._parts: dict[int, tuple[float, float, float]] = {}
        self.samples: list[ReadSample] = []
        self.frames = 0
        self.incomplete = 0

    @staticmethod
    def is_debug_frame(msg: can.Message) -> bool:
        """A frame of the debug id (standard, data, 8 bytes)."""
        return (msg.arbitration_id == ADC_DEBUG_FRAME_ID and not msg.is_extended_id
                and not msg.is_remote_frame and not msg.is_error_frame
                and msg.dlc == ADC_DEBUG_DLC)

    def on_message_received(self, msg: can.Message) -> None:
        """One frame off the bus (any id: others are ignored)."""
        if not self.is_debug_frame(msg):
            return
        f = decode_adc_debug(msg.data)
        with self._lock:
            self.frames += 1
            if f.seq != self._seq:
                if self._parts:
                    self.incomplete += 1
                self._seq, self._parts = f.seq, {}
            if f.group >= self._groups:
                return
            self._parts[f.group] = f.values_mv
            if len(self._parts) == self._groups:
                values = [v for g in range(self._groups) for v in self._parts[g]]
                self.samples.append(ReadSample(float(msg.timestamp),
                                               tuple(values[:self.n_channels])))
                self._parts = {}

    def samples_since(self, t_s: float) -> list[ReadSample]:
        """The complete samples received at ``t_s`` (s, the frames' clock) or later."""
        with self._lock:
            return [s for s in self.samples if s.t_s >= t_s]


__all__ = ["AdcReadback", "ReadSample"]
