"""The ADC debug frame on the bus (``qolo_controller.dbc``, ``Qolo_AdcDebug``).

Off by default; a vehicle file turns it on with ``status.adc_debug_period_ns``. Then,
every that many ns, the controller sends the raw values its ADC source returned for
the newest sample (``AdcSample.values``: what the driver read, ADC units, millivolts on
the reference board; before the rider calibration), so a bench can see what the
program read at its pins (``hil calibrate-stimulus --read-back program``). A sample
already sent is not sent again (nothing new: nothing on the bus).

One classic multiplexed frame, id 0x7E2, DLC 8, little-endian signals: ``AdcGroup``
0|3 (the multiplexer: frame ``g`` carries channels 3g, 3g+1, 3g+2 in vehicle channel
order), ``AdcSeq`` 3|5 (0..31, +1 per sample sent; every frame of one sample has the
same), then three signed 16-bit values at 8|16, 24|16, 40|16, 0.25 mV per count
(−8192..8191.75 mV; a value outside is clamped, NaN is sent as 0). A sample of ``n``
channels takes ⌈n/3⌉ frames, sent together on one motion tick; at most
:data:`MAX_CHANNELS` channels (the vehicle file is refused at load otherwise). The bus-load
budget (``status.bus_load_max``) counts them (:func:`adc_debug_traffic`).

Cost on the motion task: one counter on a tick that is not due; on a due tick, the
frames of one sample (as the status frame: one ``bytes`` and one frame object each).
The encoder is plain ``struct``; a test proves it byte-identical to cantools.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import can

from firmware_bridge.can.busload import CyclicFrame
from firmware_bridge.can.frame import Frame

if TYPE_CHECKING:
    from firmware_bridge.config.vehicle import VehicleConfig

ADC_DEBUG_FRAME_ID = 0x7E2
ADC_DEBUG_DLC = 8
ADC_DEBUG_MESSAGE = "Qolo_AdcDebug"
#: channels per frame, frames (multiplexer values) per sample
CHANNELS_PER_FRAME = 3
MAX_GROUPS = 8
MAX_CHANNELS = CHANNELS_PER_FRAME * MAX_GROUPS
SEQ_MODULO = 32
MV_PER_COUNT = 0.25
_RAW_MIN, _RAW_MAX = -(1 << 15), (1 << 15) - 1
MV_RANGE = (_RAW_MIN * MV_PER_COUNT, _RAW_MAX * MV_PER_COUNT)
_PACK = struct.Struct("<Bhhhx")


@dataclass(frozen=True, slots=True)
class AdcDebugFrame:
    """One decoded frame: its group, the sample's sequence number, three values (mV)."""

    group: int
    seq: int
    values_mv: tuple[float, float, float]

    def channels(self) -> range:
        """The channel indices (vehicle order) this frame's values belong to."""
        first = self.group * CHANNELS_PER_FRAME
        return range(first, first + CHANNELS_PER_FRAME)


def _raw(mv: float) -> int:
    if math.isnan(mv):
        return 0
    r = round(mv / MV_PER_COUNT) if math.isfinite(mv) else (_RAW_MAX if mv > 0 else _RAW_MIN)
    return _RAW_MIN if r < _RAW_MIN else min(r, _RAW_MAX)


def encode_adc_debug(group: int, seq: int, values_mv: Sequence[float]) -> bytes:
    """The 8 payload bytes of group ``group`` (0..7) of sample ``seq`` (mod 32): up to three
    values (mV; missing ones sent as 0)."""
    v = [*values_mv[:CHANNELS_PER_FRAME], *[0.0] * (CHANNELS_PER_FRAME - len(values_mv))]
    return _PACK.pack((group & 0x7) | (seq % SEQ_MODULO) << 3, _raw(v[0]), _raw(v[1]),
                      _raw(v[2]))


def decode_adc_debug(data: bytes | bytearray) -> AdcDebugFrame:
    """The inverse of :func:`encode_adc_debug`.

    Raises:
        ValueError: not exactly 8 bytes.
    """
    if len(data) != ADC_DEBUG_DLC:
        raise ValueError(f"ADC debug frame needs {ADC_DEBUG_DLC} bytes, got {len(data)}")
    head, a, b, c = _PACK.unpack(bytes(data))
    return AdcDebugFrame(head & 0x7, head >> 3, (a * MV_PER_COUNT, b * MV_PER_COUNT,
                                                 c * MV_PER_COUNT))


def groups_of(n_channels: int) -> int:
    """Frames per sample of ``n_channels`` channels."""
    return -(-n_channels // CHANNELS_PER_FRAME)


def build_adc_debug_frames(values_mv: Sequence[float], seq: int, t_ns: int) -> list[Frame]:
    """The frames of one sample (timestamp = run time ``t_ns / 1e9`` s), marked as sent;
    no I/O."""
    k = CHANNELS_PER_FRAME
    return [Frame(arbitration_id=ADC_DEBUG_FRAME_ID, is_extended_id=False, is_rx=False,
                  data=encode_adc_debug(g, seq, values_mv[g * k:(g + 1) * k]),
                  timestamp=t_ns / 1e9)
            for g in range(groups_of(len(values_mv)))]


class AdcDebugPublisher:
    """Sends the newest sample's raw values every ``period_ticks`` motion ticks (module
    docstring); called by :class:`~firmware_bridge.can.status.StatusPublisher` after the
    status frame. A failed send is counted (``tx_errors``), never raised: not on the
    safety path.

    Args:
        bus: the bus the status frame is on.
        period_ticks: motion ticks per debug sample (:func:`adc_debug_period_ticks`).
        log: called with each frame sent, as the status publisher does.
    """

    __slots__ = ("_bus", "_last", "_log", "_n", "_seq", "period_ticks", "tx_errors",
                 "tx_frames")

    def __init__(self, bus: can.BusABC, period_ticks: int, *,
                 log: Callable[[can.Message], None] | None = None) -> None:
        if period_ticks < 1:
            raise ValueError(f"period_ticks must be >= 1 (got {period_ticks})")
        self._bus = bus
        self._log = log
        self.period_ticks = period_ticks
        self._n = 0
        self._seq = 0
        self._last: Any = None
        self.tx_frames = 0
        self.tx_errors = 0

    def tick(self, controller: Any, t_ns: int) -> None:
        """Count one motion tick; on every ``period_ticks``-th, send the controller's newest
        sample (``controller.sample``) unless it was sent already or there is none."""
        n = self._n
        self._n = n + 1
        if n % self.period_ticks:
            return
        sample = controller.sample
        if sample is None or sample is self._last:
            return
        self._last = sample
        seq = self._seq
        self._seq = (seq + 1) % SEQ_MODULO
        for frame in build_adc_debug_frames(sample.values, seq, t_ns):
            try:
                self._bus.send(frame)
            except (can.CanError, OSError):
                self.tx_errors += 1
                continue
            self.tx_frames += 1
            if self._log is not None:
                self._log(frame)


def adc_debug_period_ticks(vehicle: VehicleConfig) -> int | None:
    """Motion ticks per debug sample (``status.adc_debug_period_ns``), None when off."""
    period_ns = vehicle.status.adc_debug_period_ns
    if period_ns is None:
        return None
    return period_ns * vehicle.motion.rate_hz // 1_000_000_000


def adc_debug_traffic(vehicle: VehicleConfig) -> list[CyclicFrame]:
    """The debug frames for the bus-load budget (none when off)."""
    period_ns = vehicle.status.adc_debug_period_ns
    if period_ns is None:
        return []
    return [CyclicFrame(ADC_DEBUG_MESSAGE, groups_of(len(vehicle.channels)) * 1e9 / period_ns,
                        ADC_DEBUG_DLC)]


__all__ = ["ADC_DEBUG_DLC", "ADC_DEBUG_FRAME_ID", "ADC_DEBUG_MESSAGE", "CHANNELS_PER_FRAME",
           "MAX_CHANNELS", "MV_PER_COUNT", "MV_RANGE", "SEQ_MODULO", "AdcDebugFrame",
           "AdcDebugPublisher", "adc_debug_period_ticks", "adc_debug_traffic",
           "build_adc_debug_frames", "decode_adc_debug", "encode_adc_debug", "groups_of"]
