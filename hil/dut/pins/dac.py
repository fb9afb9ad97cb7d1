"""The bench's DAC driver: a DAC8568 / AD5668 through ``spidev`` (or the chip model,
:class:`hil.sim.pins.dac8568.Dac8568Model`, which has the same methods).

Frames are built first (:func:`frame`, :func:`setup_frames`, :func:`update_frames`:
bytes, no I/O), then sent one per chip-select cycle. Set-up: software reset, the
internal reference up (when configured), the LDAC register 0 (outputs change only
on an update command), every channel powered up, the clear code zero scale. An
update of all channels writes the input registers of all but the last, then the
last with "write and update all": the 8 outputs change together (software LDAC).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from firmware_bridge.errors import QoloError
from hil.sim.pins.config import DAC_CHANNELS, DAC_CODES, DacConfig
from hil.sim.pins.dac8568 import (
    CLEAR_CODE,
    INTERNAL_REF,
    LDAC_REGISTER,
    POWER,
    SOFTWARE_RESET,
    SPI_MODE,
    WRITE_INPUT,
    WRITE_UPDATE_ALL,
)

ALL_CHANNELS_MASK = (1 << DAC_CHANNELS) - 1


class DacError(QoloError):
    """The DAC cannot be opened (no spidev package, no device): one line, exit 2."""


def frame(command: int, address: int = 0, data: int = 0, feature: int = 0) -> list[int]:
    """One 32-bit frame as 4 bytes, MSB first: prefix 0000, command, address, 16 data bits,
    4 feature bits."""
    word = (command & 0xF) << 24 | (address & 0xF) << 20 | (data & 0xFFFF) << 4 | feature & 0xF
    return list(word.to_bytes(4, "big"))


def setup_frames(cfg: DacConfig) -> list[list[int]]:
    """The set-up's frames (module docstring)."""
    out = [frame(SOFTWARE_RESET)]
    if cfg.internal_reference:
        out.append(frame(INTERNAL_REF, feature=1))
    out.append(frame(LDAC_REGISTER))
    out.append(_low_bits(frame(POWER), ALL_CHANNELS_MASK))   # mode 00 (up) on all channels
    out.append(frame(CLEAR_CODE))
    return out


def _low_bits(f: list[int], value: int) -> list[int]:
    """``f`` with its low byte (DB7..0) set to ``value``."""
    return [*f[:3], value & 0xFF]


def update_frames(codes: Sequence[int]) -> list[list[int]]:
    """The frames that set DAC outputs 0..len(codes)-1 to ``codes`` at once."""
    if not codes:
        return []
    last = len(codes) - 1
    return [frame(WRITE_INPUT, ch, c) for ch, c in enumerate(codes[:last])] + [
        frame(WRITE_UPDATE_ALL, last, codes[last])]


class DacDriver:
    """The DAC over an opened ``spidev.SpiDev``-like ``spi`` (``writebytes``, ``close``)."""

    def __init__(self, cfg: DacConfig, spi: Any) -> None:
        self.cfg = cfg
        self._spi = spi
        self.codes: list[int] = [cfg.code_min] * DAC_CHANNELS
        self.updates = 0

    def setup(self) -> None:
        """Reset and configure the chip (module docstring); every output to ``code_min``."""
        self._spi.max_speed_hz = self.cfg.spi_max_speed_hz
        self._spi.mode = SPI_MODE
        for f in setup_frames(self.cfg):
            self._spi.writebytes(f)
        self.write_codes(self.codes)

    def code_of_mv(self, mv: float) -> int:
        """The code whose ideal output is nearest ``mv`` (mV), within ``code_min..code_max``."""
        code = round(mv / self.cfg.full_scale_mv * DAC_CODES)
        return max(self.cfg.code_min, min(self.cfg.code_max, code))

    def mv_of_code(self, code: int) -> float:
        """The ideal output of ``code``, mV."""
        return code * self.cfg.full_scale_mv / DAC_CODES

    def write_codes(self, codes: Sequence[int]) -> None:
        """Set outputs 0..len(codes)-1 together (codes clipped to ``code_min..code_max``)."""
        clipped = [max(self.cfg.code_min, min(self.cfg.code_max, int(c))) for c in codes]
        for f in update_frames(clipped):
            self._spi.writebytes(f)
        self.codes[:len(clipped)] = clipped
        self.updates += 1

    def close(self) -> None:
        """Close the SPI device (an OSError is ignored: it may be gone)."""
        try:
            self._spi.close()
        except OSError:
            pass

    @classmethod
    def open_spidev(cls, cfg: DacConfig) -> DacDriver:
        """The real chip on ``/dev/spidev<bus>.<device>``, set up.

        Raises:
            DacError: spidev is not installed or the device cannot be opened (one line).
        """
        try:
            import spidev
        except ImportError:
            raise DacError("dac: the spidev package is not installed (pip install spidev)"
                           ) from None
        spi = spidev.SpiDev()
        try:
            spi.open(cfg.spi_bus, cfg.spi_device)
        except OSError as err:
            raise DacError(f"dac: cannot open /dev/spidev{cfg.spi_bus}.{cfg.spi_device}: "
                           f"{err}") from None
        drv = cls(cfg, spi)
        drv.setup()
        return drv


__all__ = ["DacDriver", "DacError", "frame", "setup_frames", "update_frames"]
