"""Stand-in for the ``spidev`` package under ``--stimulus dac`` (the bench puts this
directory first on the program's ``PYTHONPATH``): ``SpiDev`` talks to the emulated
ADS1256 (:func:`hil.sim.pins.device.device`), byte for byte; opened at the address the
configuration gives the bench's DAC (an emulated bench, ``hil bench --stimulus dac``), to
the DAC8568 model (:func:`hil.sim.pins.device.dac_device`)."""

from __future__ import annotations

from hil.sim.pins.dac8568 import Dac8568Model
from hil.sim.pins.device import PinsDevice, dac_device, device


class SpiDev:
    """``spidev.SpiDev`` as the ADS1256 driver uses it."""

    def __init__(self) -> None:
        self.max_speed_hz = 0
        self.mode = 0
        self.no_cs = False
        self._dev: PinsDevice | None = None
        self._dac: Dac8568Model | None = None

    def open(self, bus: int, dev: int) -> None:
        dac = dac_device(bus, dev)
        if dac is not None:
            self._dac = dac.chip
            return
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
        if self._dac is not None:   # the chip sees the clock and mode of this transfer
            self._dac.max_speed_hz, self._dac.mode = self.max_speed_hz, self.mode
            self._dac.writebytes(list(data))
            return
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
        self._dac = None
