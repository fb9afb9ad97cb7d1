"""A register-level model of the TI ADS1256, written from its datasheet (SBAS288K),
behind ``spidev.SpiDev``- and ``gpiod`` line-request-like objects with the methods
the shipped driver (:mod:`firmware_bridge.adc.ads1256`) uses (``writebytes`` /
``readbytes``; ``get_value`` / ``set_value``).

Modelled: the commands (WAKEUP, RDATA, RDATAC, SDATAC, RREG, WREG, SELFCAL, SYNC,
STANDBY, RESET), the register file (STATUS, MUX, ADCON, DRATE, IO, OFC0..2,
FSC0..2) with reset values, RDATAC mode (only SDATAC/RESET are heard), DRDY
timing on the model's clock (SPI bytes take 8/f_SCLK; after SYNC/WAKEUP DRDY stays
high for the settling time t18 of Table 13, then conversions follow every
1/data rate; DRDY goes high when data are read), SELFCAL and auto-calibration
(ACAL: DRDY high while calibrating after a write to ADCON/DRATE/STATUS-BUFEN),
24-bit two's complement codes clipped at full scale (Table 16), and the
datasheet's "combination of the previous and current input" when the MUX
changes without a SYNC. A conversion samples its input at the instant it completes,
so the channels of one scan are taken t18 apart (the per-channel skew).

Time: the model's own clock, advanced by the SPI bytes and the DRDY polls
(deterministic, the unit tests), and with ``clock_ns`` also kept up with that clock
(wall clock: the device shim of ``--stimulus dac``). Inputs: :attr:`Ads1256Model.inputs_mv`
(AIN0..7, AINCOM), or ``pin_mv(ain, t_ns)``. Faults: ``drdy_stuck_high``, ``drop_sync``.
Timing violations the driver commits (t6 not waited, a command while calibrating) are
recorded in :attr:`Ads1256Model.violations`; ``on_data(t_ns, ain, code, mv)`` is told
each conversion result read out (RDATA), with the input it converted.
"""

from __future__ import annotations

import enum
from collections.abc import Callable

from firmware_bridge.config import ADS1256_DRATE

#: Table 13: settling time t18 (ms) per data rate
T18_MS = {30000: 0.21, 15000: 0.25, 7500: 0.31, 3750: 0.44, 2000: 0.68, 1000: 1.18,
          500: 2.18, 100: 10.18, 60: 16.84, 50: 20.18, 30: 33.51, 25: 40.18, 15: 66.84,
          10: 100.18, 5: 200.18}
RATE_OF_CODE = {code: rate for rate, code in ADS1256_DRATE.items()}
RESET_REGS = [0x30, 0x01, 0x20, 0xF0, 0xE0, 0, 0, 0, 0, 0, 0x40]  # ID 3 in STATUS
POLL_NS = 1_000          # one GPIO read costs this much model time
CALIBRATION_NS = 800_000  # self-calibration duration used by the model
N_INPUTS = 9             # AIN0..7 and AINCOM
AINCOM = 8
#: t6 (DIN command to DOUT data) = 50 f_CLKIN periods (datasheet Timing Characteristics)
T6_CLKIN = 50
RESET_CMD, SDATAC_CMD, RDATAC_CMD, SYNC_CMD, WAKEUP_CMD = 0xFE, 0x0F, 0x03, 0xFC, 0x00
RDATA_CMD, SELFCAL_CMD, RREG_CMD, WREG_CMD = 0x01, 0xF0, 0x10, 0x50
N_REGS = 11
DataTap = Callable[[int, int, int, float], None]


class Value(enum.Enum):
    """Like ``gpiod.line.Value``."""

    INACTIVE = 0
    ACTIVE = 1


class Ads1256Model:
    """The chip (module docstring). ``vref_mv``: VREFP − VREFN, mV; ``sclk_hz``: the SPI
    clock, Hz; ``clkin_hz``: the master clock, Hz; ``clock_ns``: a clock (ns) the model
    keeps up with; ``pin_mv``: the voltage (mV) at input ``ain`` at time ``t_ns`` (else
    :attr:`inputs_mv`); ``on_data``: told each conversion result read out."""

    def __init__(self, vref_mv: float = 2500.0, sclk_hz: int = 1_920_000,
                 clkin_hz: int = 7_680_000, *, clock_ns: Callable[[], int] | None = None,
                 pin_mv: Callable[[int, int], float] | None = None,
                 on_data: DataTap | None = None) -> None:
        self._clock_ns = clock_ns
        self._t_origin_ns = clock_ns() if clock_ns is not None else 0
        self._pin_mv = pin_mv
        self.on_data = on_data
        self.t_ns = 0
        self.vref_mv = vref_mv
        self.byte_ns = round(8e9 / sclk_hz)
        self.clk_ns = 1e9 / clkin_hz
        self.regs = list(RESET_REGS)
        self.inputs_mv = [0.0] * N_INPUTS
        self.rdatac = True                   # conservative: SDATAC needed before RREG/WREG
        self.drdy_stuck_high = False
        self.drop_sync = False
        self.violations: list[str] = []
        #: conversions that completed after a MUX change before a SYNC (a mix of inputs)
        self.mixed = 0
        self.log: list[list[int]] = []       # SPI transactions (CS low .. high)
        self._cur: list[int] | None = None
        self._out: list[int] = []
        self._out_ready_ns = 0
        self._data = 0
        self._data_ain = 0
        self._data_mv = 0.0
        self._data_ready = False             # DRDY low
        self._next_conv_ns: int | None = None
        self._busy_until_ns = 0
        self._mux_changed_since_sync = False
        self._prev_input_mv = 0.0
        self._pending: list[int] = []
        self._read_was_data = False
        self._synced = False
        self._restart()

    # -- analog side -------------------------------------------------------------
    @property
    def pga(self) -> int:
        return 1 << (self.regs[2] & 0x7)

    @property
    def rate(self) -> int:
        return RATE_OF_CODE.get(self.regs[3], 30000)

    def _pin(self, ain: int, t_ns: int) -> float:
        if self._pin_mv is None or ain == AINCOM:
            return self.inputs_mv[ain] if ain < N_INPUTS else 0.0
        return self._pin_mv(ain, t_ns)

    def input_mv(self, t_ns: int | None = None) -> float:
        """AINP − AINN as the MUX selects them, mV (at ``t_ns``, default now)."""
        t = self.t_ns if t_ns is None else t_ns
        mux = self.regs[1]
        return self._pin((mux >> 4) & 0xF, t) - self._pin(mux & 0xF, t)

    def code_of(self, mv: float) -> int:
        """The conversion code of ``mv`` at the input (Table 16, clipped at full scale)."""
        fs = 2.0 * self.vref_mv / self.pga
        if mv >= fs:
            return 0x7FFFFF
        if mv <= -fs * (1 << 23) / ((1 << 23) - 1):
            return -0x800000
        return max(-0x800000, min(0x7FFFFF, round(mv / fs * ((1 << 23) - 1))))

    # -- time --------------------------------------------------------------------
    def _restart(self) -> None:
        self._data_ready = False
        self._next_conv_ns = self.t_ns + round(T18_MS[self.rate] * 1e6)
        self._mux_changed_since_sync = False
        self._prev_input_mv = self.input_mv()

    def _sync(self) -> None:
        """Keep up with ``clock_ns`` (if given): the model's time never runs behind it."""
        if self._clock_ns is not None:
            self.advance(self._clock_ns() - self._t_origin_ns - self.t_ns)

    def advance(self, ns: int) -> None:
        """Let ``ns`` of model time pass (conversions complete on the way)."""
        if ns > 0:
            self.t_ns += int(ns)
        if self._next_conv_ns is None or self._next_conv_ns > self.t_ns:
            return   # the common case (a poll, a byte): nothing completes
        period_ns = round(1e9 / self.rate)
        while self._next_conv_ns is not None and self._next_conv_ns <= self.t_ns:
            if not self._mux_changed_since_sync:  # only the newest of these is ever seen
                self._next_conv_ns += (self.t_ns - self._next_conv_ns) // period_ns * period_ns
            now_mv = self.input_mv(self._next_conv_ns)
            if self._mux_changed_since_sync:  # datasheet: a combination of both inputs
                mv = (self._prev_input_mv + now_mv) / 2
                self._mux_changed_since_sync = False
                self.mixed += 1
            else:
                mv = now_mv
            self._data, self._data_mv = self.code_of(mv), mv
            self._data_ain = (self.regs[1] >> 4) & 0xF
            self._prev_input_mv = now_mv
            self._data_ready = True
            self._next_conv_ns += period_ns

    def drdy_low(self) -> bool:
        """Whether DRDY is low (a conversion result is ready)."""
        self._sync()
        return self._data_ready and not self.drdy_stuck_high and self.t_ns >= self._busy_until_ns

    def ns_until_drdy(self) -> int | None:
        """Model ns until DRDY would fall by itself (0: it is low; None: not by itself,
        e.g. conversions stopped by SYNC or DRDY stuck)."""
        if self.drdy_low():
            return 0
        if self.drdy_stuck_high or self._next_conv_ns is None:
            return None
        # on the clock the model keeps up with: it runs ahead by the bytes' time only
        now = (self._clock_ns() - self._t_origin_ns if self._clock_ns is not None
               else self.t_ns)
        return max(0, max(self._next_conv_ns, self._busy_until_ns) - now)

    def hardware_reset(self) -> None:
        """The RESET pin released: registers to their reset values, conversions restart."""
        self.regs = list(RESET_REGS)
        self._restart()

    # -- SPI ------------------------------------------------------------------------
    def cs(self, low: bool) -> None:
        """Chip select driven low (a transaction starts) or high (it ends)."""
        self._sync()
        if low:
            self._cur, self._pending, self._out = [], [], []
        elif self._cur is not None:
            self.log.append(self._cur)
            self._cur = None

    def write(self, data: list[int]) -> None:
        """Bytes on DIN (each takes 8 SCLK periods)."""
        self._sync()
        if self._cur is None:
            self.violations.append("SPI write with CS high")
            return
        for b in data:
            self.advance(self.byte_ns)
            self._cur.append(b)
            self._pending.append(b)
            self._command()

    def read(self, n: int) -> list[int]:
        """``n`` bytes from DOUT (zeros when the chip has nothing to send)."""
        self._sync()
        if self.t_ns < self._out_ready_ns:
            self.violations.append("data read before t6 elapsed")
        out = []
        for _ in range(n):
            self.advance(self.byte_ns)
            out.append(self._out.pop(0) if self._out else 0)
        if self._out == [] and self._read_was_data:
            self._data_ready = False  # DRDY returns high once the data are read
        return out

    def _command(self) -> None:
        p = self._pending
        cmd = p[0]
        if self.t_ns < self._busy_until_ns and cmd != RESET_CMD:
            self.violations.append(f"command 0x{cmd:02X} while calibrating")
        if self.rdatac and cmd not in (SDATAC_CMD, RESET_CMD):
            p.clear()
            return
        t6 = self.t_ns + round(T6_CLKIN * self.clk_ns)
        if cmd == RESET_CMD:
            self.regs = list(RESET_REGS)
            self.rdatac = True
            self._restart()
        elif cmd == SDATAC_CMD:
            self.rdatac = False
        elif cmd == RDATAC_CMD:
            self.rdatac = True
        elif cmd == SYNC_CMD:
            if not self.drop_sync:
                self._next_conv_ns = None  # conversion stopped until WAKEUP
                self._data_ready = False
                self._synced = True
        elif cmd == WAKEUP_CMD:
            if self._synced:
                self._synced = False
                self._restart()
        elif cmd == RDATA_CMD:
            d = self._data & 0xFFFFFF
            self._out = [d >> 16, (d >> 8) & 0xFF, d & 0xFF]
            self._out_ready_ns = t6
            self._read_was_data = True
            if self.on_data is not None:
                self.on_data(self.t_ns, self._data_ain, self._data, self._data_mv)
        elif cmd == SELFCAL_CMD:
            self._calibrate()
        elif cmd & 0xF0 in (RREG_CMD, WREG_CMD) and not self._register_command(p, cmd, t6):
            return   # more bytes of the command to come
        p.clear()

    def _register_command(self, p: list[int], cmd: int, t6: int) -> bool:
        """RREG / WREG once their bytes are in; False while more are expected."""
        if len(p) < 2:
            return False
        reg, count = cmd & 0x0F, (p[1] & 0x0F) + 1
        if cmd & 0xF0 == RREG_CMD:
            self._out = [self.regs[(reg + k) % N_REGS] for k in range(count)]
            self._out_ready_ns = t6
            self._read_was_data = False
            return True
        if len(p) < 2 + count:
            return False
        old = list(self.regs)
        for k, v in enumerate(p[2:2 + count]):
            r = (reg + k) % N_REGS
            self.regs[r] = (v & 0x0E) | (old[0] & 0xF1) if r == 0 else v
        if self.regs[1] != old[1]:
            self._mux_changed_since_sync = True
        acal = self.regs[0] & 0x04
        if acal and (self.regs[2] != old[2] or self.regs[3] != old[3]
                     or (self.regs[0] ^ old[0]) & 0x02):
            self._calibrate()
        return True

    def _calibrate(self) -> None:
        self._busy_until_ns = self.t_ns + CALIBRATION_NS
        self._data_ready = False
        self._next_conv_ns = self._busy_until_ns + round(T18_MS[self.rate] * 1e6)


class ModelSpiDev:
    """``spidev.SpiDev`` as the driver uses it, wired to a chip model."""

    def __init__(self, chip: Ads1256Model) -> None:
        self.chip = chip
        self.max_speed_hz = 0
        self.mode = 0
        self.no_cs = False
        self.closed = False

    def writebytes(self, data: list[int]) -> None:
        self.chip.write(list(data))

    def readbytes(self, n: int) -> list[int]:
        return self.chip.read(n)

    def close(self) -> None:
        self.closed = True


class ModelLineRequest:
    """A ``gpiod`` LineRequest as the driver uses it (DRDY in, CS and RESET out)."""

    def __init__(self, chip: Ads1256Model, drdy: int, cs: int, reset: int | None) -> None:
        self.chip, self.drdy, self.cs, self.reset = chip, drdy, cs, reset
        self.released = False

    def get_value(self, line: int) -> Value:
        if line != self.drdy:
            raise ValueError(f"line {line} is not an input")
        self.chip.advance(POLL_NS)
        return Value.INACTIVE if self.chip.drdy_low() else Value.ACTIVE

    def set_value(self, line: int, value: Value) -> None:
        if line == self.cs:
            self.chip.cs(value == Value.INACTIVE)
        elif line == self.reset:
            if value == Value.ACTIVE:   # RESET pin released: the chip resets
                self.chip.hardware_reset()
        else:
            raise ValueError(f"line {line} is not an output")

    def release(self) -> None:
        self.released = True


__all__ = ["T18_MS", "Ads1256Model", "ModelLineRequest", "ModelSpiDev", "Value"]
