"""Stand-in for the ``spidev`` package under ``--stimulus dac`` (the bench puts this
directory first on the program's ``PYTHONPATH``): ``SpiDev`` talks to the emulated
ADS1256 (:func:`hil.sim.pins.device.device`), byte for byte."""

from __future__ import annotations

from hil.sim.pins.device import PinsDevice, device


class SpiDev:
    """``spidev.SpiDev`` as the ADS1256 driver uses it."""

    def __init__(self) -> None:
        self.max_speed_hz = 0
        self.mode = 0
        self.no_cs = False
        self._dev: PinsDevice | None = None

    def open(self, bus: int, dev: int) -> None:
        self._dev = device()

    @classmethod
    def on(cls, dev: PinsDevice) -> SpiDev:
        """Opened on ``dev`` (the bench's own process: ``hil calibrate-stimulus``)."""
        spi = cls()
        spi._dev = dev
        return spi

    def _device(self) -> PinsDevice:
        if self._dev is None:
            raise OSError("SpiDev: not open")
        return self._dev

    def writebytes(self, data: list[int]) -> None:
        d = self._device()
        with d.lock:
            d.polls_in_a_row = 0
            d.chip.write(list(data))

    def readbytes(self, n: int) -> list[int]:
        d = self._device()
        with d.lock:
            d.polls_in_a_row = 0
            return d.chip.read(n)

    def close(self) -> None:
        self._dev = None
