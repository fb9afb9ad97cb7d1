"""A model of the TI DAC8568 (and the pin- and command-compatible ADI AD5668), written
from the datasheet (SBAS430), behind a ``spidev.SpiDev``-like object.

The input shift register takes 32-bit frames, MSB first, one per SYNC (chip select)
low..high, latched on SCLK's falling edge (SPI mode 1):

=========  ========================================================================
DB31..28   prefix, 0000
DB27..24   command C3..C0 (below)
DB23..20   address A3..A0: DAC A..H = 0..7, 1111 = all
DB19..4    data, 16 bits
DB3..0     feature bits (the command's options where it takes them)
=========  ========================================================================

Commands: 0 write input register n; 1 update DAC register n (software LDAC);
2 write input register n and update all; 3 write and update n; 4 power down / up
(DB9..8 the mode: 00 up, 01 1 kΩ to GND, 10 100 kΩ to GND, 11 Hi-Z; DB7..0 the
channels); 5 the clear code register (DB1..0: 00 zero, 01 mid, 10 full scale,
11 CLR ignored); 6 the LDAC register (DB7..0: a channel whose bit is set updates at
once on an input write, LDAC overridden); 7 software reset (power-on state);
8 internal reference (DB0: 1 powered up, static mode). At power-on: registers zero,
all channels up, the internal reference off (DAC8568A), LDAC register 0.

Output: VOUT = 2 · VREF · D / 2^16 with the reference up (internal 2.5 V, or an
external one), never below the zero-code error (the amplifier does not reach 0 V);
0 V with no reference or the channel powered down. An incomplete frame (SYNC high
before the 32nd bit) is ignored, as the datasheet says; a frame arriving sooner
than 32 SCLK periods after the one before, or a clock above 50 MHz, is recorded in
:attr:`Dac8568Model.violations`. Fault: :attr:`frozen` (the chip stops updating
its outputs: the bench's "DAC stops updating").
"""

from __future__ import annotations

from collections.abc import Callable

from hil.sim.pins.config import (
    DAC_CHANNELS,
    DAC_CODES,
    DAC_INTERNAL_VREF_MV,
    DAC_OUTPUT_GAIN,
    DAC_SCLK_MAX_HZ,
)

FRAME_BYTES = 4
FRAME_BITS = 8 * FRAME_BYTES
ALL_CHANNELS = 0xF
WRITE_INPUT, UPDATE_DAC, WRITE_UPDATE_ALL, WRITE_UPDATE_N = 0, 1, 2, 3
POWER, CLEAR_CODE, LDAC_REGISTER, SOFTWARE_RESET, INTERNAL_REF = 4, 5, 6, 7, 8
SPI_MODE = 0b01
#: clear code register values -> the code a CLR pulse loads
CLEAR_CODES = {0b00: 0, 0b01: DAC_CODES // 2, 0b10: DAC_CODES - 1}
OutputTap = Callable[[int, list[float]], None]


class Dac8568Model:
    """The chip (module docstring). ``external_vref_mv``: the voltage on VREF when the
    internal reference is off (None: nothing there); ``zero_code_error_mv``: the output at
    code 0; ``clock_ns``: the time (ns) a frame arrives; ``on_output(t_ns, volts_mv)``:
    told the 8 outputs each time one changes."""

    def __init__(self, *, external_vref_mv: float | None = None,
                 zero_code_error_mv: float = 1.0, clock_ns: Callable[[], int] | None = None,
                 on_output: OutputTap | None = None) -> None:
        self.external_vref_mv = external_vref_mv
        self.zero_code_error_mv = zero_code_error_mv
        self._clock_ns = clock_ns
        self.on_output = on_output
        self.max_speed_hz = 0
        self.mode = 0
        self.frozen = False
        self.violations: list[str] = []
        self.frames: list[int] = []
        self._last_frame_ns: int | None = None
        self.reset()

    def reset(self) -> None:
        """The power-on state (also command 7)."""
        self.input = [0] * DAC_CHANNELS
        self.dac = [0] * DAC_CHANNELS
        self.power_mode = [0] * DAC_CHANNELS
        self.ldac_mask = 0
        self.clear_code = 0b00
        self.internal_ref = False
        self._emit()

    # -- the outputs ----------------------------------------------------------------
    @property
    def vref_mv(self) -> float:
        """The reference in use, mV (0: none)."""
        if self.internal_ref:
            return DAC_INTERNAL_VREF_MV
        return self.external_vref_mv or 0.0

    def output_mv(self, ch: int) -> float:
        """Output ``ch``'s voltage, mV."""
        if self.power_mode[ch] or self.vref_mv <= 0:
            return 0.0
        ideal = DAC_OUTPUT_GAIN * self.vref_mv * self.dac[ch] / DAC_CODES
        return max(ideal, self.zero_code_error_mv)

    def outputs_mv(self) -> list[float]:
        return [self.output_mv(ch) for ch in range(DAC_CHANNELS)]

    def _emit(self) -> None:
        if self.on_output is not None:
            self.on_output(self._now(), self.outputs_mv())

    def _now(self) -> int:
        return self._clock_ns() if self._clock_ns is not None else 0

    # -- the SPI side -----------------------------------------------------------------
    def writebytes(self, data: list[int]) -> None:
        """One SYNC low..high: a frame of 4 bytes (anything shorter is ignored)."""
        if self.max_speed_hz > DAC_SCLK_MAX_HZ:
            self.violations.append(f"SCLK {self.max_speed_hz} Hz above {DAC_SCLK_MAX_HZ}")
        if self.mode != SPI_MODE:
            self.violations.append(f"SPI mode {self.mode} (the chip latches on the falling "
                                   "edge: mode 1)")
        if len(data) != FRAME_BYTES:
            self.violations.append(f"a frame of {len(data)} bytes (SYNC must span 32 bits)")
            return
        now = self._now()
        if self._clock_ns is not None and self.max_speed_hz > 0:
            gap_ns = FRAME_BITS * 1e9 / self.max_speed_hz
            if self._last_frame_ns is not None and now - self._last_frame_ns < gap_ns:
                self.violations.append("a frame sooner than 32 SCLK periods after the last")
            self._last_frame_ns = now
        frame = int.from_bytes(bytes(data), "big")
        self.frames.append(frame)
        self.command(frame)

    def close(self) -> None:
        """As ``SpiDev.close`` (nothing to release)."""

    def command(self, frame: int) -> None:
        """Execute one 32-bit frame."""
        if frame >> 28:
            self.violations.append(f"frame 0x{frame:08X}: prefix bits not 0000")
            return
        cmd, addr = (frame >> 24) & 0xF, (frame >> 20) & 0xF
        data, low = (frame >> 4) & 0xFFFF, frame & 0xFF
        chans = list(range(DAC_CHANNELS)) if addr == ALL_CHANNELS else (
            [addr] if addr < DAC_CHANNELS else [])
        before = self.outputs_mv()
        if cmd in (WRITE_INPUT, WRITE_UPDATE_ALL, WRITE_UPDATE_N):
            for ch in chans:
                self.input[ch] = data
        if cmd == WRITE_INPUT:
            self._latch([ch for ch in chans if self.ldac_mask >> ch & 1])
        elif cmd == UPDATE_DAC:
            self._latch(chans)
        elif cmd == WRITE_UPDATE_ALL:
            self._latch(list(range(DAC_CHANNELS)))
        elif cmd == WRITE_UPDATE_N:
            self._latch(chans)
        elif cmd == POWER:
            mode = (frame >> 8) & 0b11
            for ch in range(DAC_CHANNELS):
                if low >> ch & 1:
                    self.power_mode[ch] = mode
        elif cmd == CLEAR_CODE:
            self.clear_code = frame & 0b11
        elif cmd == LDAC_REGISTER:
            self.ldac_mask = low
        elif cmd == SOFTWARE_RESET:
            self.reset()
            return
        elif cmd == INTERNAL_REF:
            self.internal_ref = bool(frame & 1)
        else:
            self.violations.append(f"frame 0x{frame:08X}: command {cmd} not defined")
            return
        if self.outputs_mv() != before:
            self._emit()

    def _latch(self, chans: list[int]) -> None:
        if self.frozen:
            return
        for ch in chans:
            self.dac[ch] = self.input[ch]

    def clear(self) -> None:
        """A CLR pin pulse: every DAC register loads the clear code (unless ignored)."""
        code = CLEAR_CODES.get(self.clear_code)
        if code is None or self.frozen:
            return
        self.input = [code] * DAC_CHANNELS
        self.dac = [code] * DAC_CHANNELS
        self._emit()


__all__ = ["ALL_CHANNELS", "CLEAR_CODE", "FRAME_BYTES", "INTERNAL_REF", "LDAC_REGISTER", "POWER",
           "SOFTWARE_RESET", "UPDATE_DAC", "WRITE_INPUT", "WRITE_UPDATE_ALL", "WRITE_UPDATE_N",
           "Dac8568Model"]
