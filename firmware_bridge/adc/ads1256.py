"""``ads1256``: the TI ADS1256 (Waveshare High-Precision AD/DA board) as an AdcSource.

Linux spidev for SPI (mode 1, SCLK <= f_CLKIN/4) and a GPIO line for DRDY (the
``gpiod`` v2 bindings); chip select and reset are GPIO lines too on that board.
Both packages are the optional extras ``qolo-hil[vehicle]`` and are imported only
by :meth:`Ads1256Adc.open_device`; without them, or without the device, the
program fails at start with one line (:class:`~firmware_bridge.errors.AdcError`).

Set-up (datasheet SBAS288, "Command Definitions"): RESET, wait for DRDY, SDATAC,
WREG STATUS..DRATE (4 registers: STATUS with ORDER=0, ACAL, BUFEN; MUX to the
first channel against AINCOM; ADCON with the PGA, clock out and sensor detect
off; DRATE), wait for DRDY (with ACAL the write starts a calibration), RREG of
the same registers (read back and compared), SELFCAL, wait
for DRDY. Then the input cycling of the datasheet's Figure 19, per channel, with SYNC
first: DRDY low -> SYNC -> WREG MUX (next channel) -> WAKEUP -> RDATA (the conversion
of the channel converted before). SYNC first because the chip keeps converting: in
Figure 19's order (MUX, then SYNC) a conversion that ends between the MUX write and
SYNC (the driver slower than one conversion: 33 us at 30000 SPS) is "a combination
of the previous and current input", and RDATA reads it; after SYNC no conversion
ends, the data register holds the one DRDY announced, and the MUX changes in peace
(found by ``hil run --dut process --stimulus dac``). One scan of n channels takes
n conversions.

Conversion data: 24-bit two's complement, MSB first; 1 LSB =
2·VREF / (PGA·(2^23 − 1)), so 7FFFFFh is +2·VREF/PGA (positive full scale, also
every input above it) and 800000h is below −2·VREF/PGA (negative full scale).

What the datasheet implies for the failure cases, and what the driver does:

* DRDY never falls (no conversion completes; chip unpowered or hung): after
  ``drdy_timeout_s`` the scan is abandoned and counted (``drdy_timeouts``); no
  sample is published, so the controller's sensor health sees a stale sample.
* SYNC not executed (a lost command byte): "the ADS1256 fully settles before
  DRDY goes low" only after SYNC; without it the next data "represent a
  combination of the previous and current input signal and should be
  discarded". SYNC takes DRDY high at once, so DRDY still low right after
  SYNC/WAKEUP means the conversion was not restarted: the scan is discarded and
  counted (``unsettled``); no sample (stale, as above).
* Full-scale codes are clipped inputs: they convert to ±2·VREF/PGA, which sensor
  health reports as saturated (+) or out of range (−) (the vehicle file is
  refused if the full scale lies below ``adc.saturation_value``).

Pacing: the vehicle program scans once every ``1 / intent.rate_hz`` (the sample
rate the vehicle file sets), each scan restarting the first channel's conversion
(SYNC) so every value is taken then, not left from the scan before. Each
published sample makes the source's :attr:`~Ads1256Adc.arrival_fd` (a pipe the
scan thread writes) readable: the program's loop wakes on it and runs the intent
step on the sample (:mod:`firmware_bridge.intent_trigger`).

Figures (:meth:`Ads1256Adc.figures`): ``scans`` started, ``samples`` published,
``drdy_timeouts`` and ``unsettled`` (scans abandoned, as above), and
``sample_rate_hz`` (the published samples' mean rate).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, Self

from firmware_bridge.adc import AdcOptions, AdcSample, ProgramAdcSource, SampleRate
from firmware_bridge.clock import NS_PER_S, Clock
from firmware_bridge.config import ADS1256_DRATE, Ads1256Config
from firmware_bridge.errors import AdcError, ConfigError

log = logging.getLogger(__name__)

# Commands (datasheet Table 24)
WAKEUP, RDATA, RDATAC, SDATAC = 0x00, 0x01, 0x03, 0x0F
RREG, WREG, SELFCAL, SYNC, STANDBY, RESET = 0x10, 0x50, 0xF0, 0xFC, 0xFD, 0xFE
# Registers (datasheet Table 23)
REG_STATUS, REG_MUX, REG_ADCON, REG_DRATE, REG_IO = 0, 1, 2, 3, 4
AINCOM = 0x8
FULL_SCALE_CODE = (1 << 23) - 1
#: t6 (DIN command to DOUT data) = 50 f_CLKIN periods; t11 (between SYNC and WAKEUP)
#: = 24 f_CLKIN periods (datasheet Timing Characteristics)
T6_CLKIN, T11_CLKIN = 50, 24


def status_register(cfg: Ads1256Config) -> int:
    """STATUS: ORDER = 0 (MSB first), ACAL, BUFEN."""
    return int(cfg.auto_calibration) << 2 | int(cfg.input_buffer) << 1


def adcon_register(cfg: Ads1256Config) -> int:
    """ADCON: clock out off (CLK = 00), sensor detect off (SDCS = 00), PGA."""
    return (cfg.pga_gain.bit_length() - 1) & 0x7


def mux_register(ain: int) -> int:
    """MUX: AINP = AINx, AINN = AINCOM (single-ended)."""
    return (ain & 0xF) << 4 | AINCOM


def setup_transactions(cfg: Ads1256Config, first_ain: int) -> list[list[int]]:
    """The set-up's SPI transactions, byte-exact (each one chip select low..high)."""
    regs = [status_register(cfg), mux_register(first_ain), adcon_register(cfg),
            ADS1256_DRATE[cfg.data_rate_sps]]
    return [[RESET], [SDATAC], [WREG | REG_STATUS, len(regs) - 1, *regs],
            [RREG | REG_STATUS, len(regs) - 1], [SELFCAL]]


def code_to_mv(code: int, vref_mv: float, pga: int) -> float:
    """A 24-bit two's complement code as mV: code · 2·VREF / (PGA·(2^23 − 1))."""
    return code * (2.0 * vref_mv / pga) / FULL_SCALE_CODE


def decode_code(b0: int, b1: int, b2: int) -> int:
    """Three data bytes (MSB first) as a signed 24-bit integer."""
    raw = b0 << 16 | b1 << 8 | b2
    return raw - (1 << 24) if raw & 0x800000 else raw


@dataclass(slots=True)
class Ads1256Counters:
    scans: int = 0
    samples: int = 0
    drdy_timeouts: int = 0
    unsettled: int = 0        # DRDY still low after SYNC/WAKEUP: data discarded

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Ads1256Adc(ProgramAdcSource):
    """The driver over spidev- and gpiod-like objects (real ones, or test fakes);
    ``qolo-controller --adc ads1256`` opens it with :meth:`from_options`.

    Args:
        cfg: the vehicle's ``adc_driver.ads1256`` section.
        channels: the vehicle's channels (``cfg.channels`` maps each to an AIN).
        spi: an opened ``spidev.SpiDev`` (``writebytes``, ``readbytes``, ``close``).
        gpio: a ``gpiod`` line request (``get_value``, ``set_value``, ``release``)
            holding DRDY (input) and CS / RESET (outputs).
        low, high: the request's ``Value.INACTIVE`` / ``Value.ACTIVE``.
        now_ns: the run clock (ns); sample times are on it.
        sleep_ns: wait this many ns (short: t6, t11).
        scan_period_ns: the scanning thread (:meth:`start`) begins a scan this often
            (ns; the program: ``1 / intent.rate_hz``); 0: back to back.
    """

    def __init__(self, cfg: Ads1256Config, channels: Sequence[str], spi: Any, gpio: Any,
                 low: Any, high: Any, now_ns: Callable[[], int],
                 sleep_ns: Callable[[int], None], scan_period_ns: int = 0) -> None:
        self.cfg = cfg
        self.channels = tuple(channels)
        self._ains = [cfg.channels[c] for c in self.channels]
        self._spi, self._gpio, self._low, self._high = spi, gpio, low, high
        self._now_ns, self._sleep_ns = now_ns, sleep_ns
        clk_ns = 1e9 / cfg.clkin_hz
        self._t6_ns = int(T6_CLKIN * clk_ns) + 1
        self._t11_ns = int(T11_CLKIN * clk_ns) + 1
        self._timeout_ns = round(cfg.drdy_timeout_s * 1e9)
        self.counters = Ads1256Counters()
        self._rate = SampleRate()
        self.origin = (f"spidev{cfg.spi_bus}.{cfg.spi_device}, DRDY {cfg.gpio_chip} "
                       f"line {cfg.drdy_line}")
        self._last_two: tuple[AdcSample | None, AdcSample | None] = (None, None)
        self._thread: threading.Thread | None = None
        self._running = False
        self._mux_at_first = True
        self._scan_period_ns = scan_period_ns
        #: a pipe: the scan thread writes a byte per published sample, read() drains it
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

    # -- low level -----------------------------------------------------------------
    def _xfer(self, out: list[int], n_in: int = 0) -> list[int]:
        """One transaction: CS low, write ``out``, wait t6 and read ``n_in`` bytes, CS high."""
        g = self._gpio
        g.set_value(self.cfg.cs_line, self._low)
        try:
            self._spi.writebytes(out)
            if not n_in:
                return []
            self._sleep_ns(self._t6_ns)
            return list(self._spi.readbytes(n_in))
        finally:
            g.set_value(self.cfg.cs_line, self._high)

    def _drdy_low(self) -> bool:
        return bool(self._gpio.get_value(self.cfg.drdy_line) == self._low)

    def wait_drdy(self) -> bool:
        """Wait until DRDY is low (data ready); False after ``drdy_timeout_s``."""
        end = self._now_ns() + self._timeout_ns
        while not self._drdy_low():
            if self._now_ns() >= end:
                # one last look: this thread may have been descheduled across the
                # deadline while DRDY fell (a dead board's never falls)
                return self._drdy_low()
            time.sleep(0)   # let the program's other threads have the interpreter
        return True

    # -- set-up ----------------------------------------------------------------------
    def setup(self) -> None:
        """Reset and configure the chip, self-calibrate.

        Raises:
            AdcError: DRDY never falls, or the registers do not read back as written.
        """
        steps = setup_transactions(self.cfg, self._ains[0])
        if self.cfg.reset_line is not None:  # a hardware reset pulse first (RESET pin)
            self._gpio.set_value(self.cfg.reset_line, self._low)
            self._sleep_ns(self._t6_ns)
            self._gpio.set_value(self.cfg.reset_line, self._high)
        self._xfer(steps[0])
        if not self.wait_drdy():
            raise AdcError(f"ads1256: no DRDY within {self.cfg.drdy_timeout_s:g} s after "
                           "RESET (board not powered or not connected?)")
        self._xfer(steps[1])
        self._xfer(steps[2])
        # with ACAL, this write starts a self-calibration: DRDY high until it ends
        if not self.wait_drdy():
            raise AdcError(f"ads1256: no DRDY within {self.cfg.drdy_timeout_s:g} s after "
                           "the register set-up")
        back = self._xfer(steps[3], len(steps[2]) - 2)
        want = steps[2][2:]
        # STATUS bits 7..4 are the chip ID and bit 0 is DRDY: compare bits 3..1 only
        if [back[0] & 0x0E, *back[1:]] != [want[0] & 0x0E, *want[1:]]:
            raise AdcError(f"ads1256: registers read back {[hex(b) for b in back]}, "
                           f"wrote {[hex(b) for b in want]} (SPI wiring or mode?)")
        self._xfer(steps[4])
        if not self.wait_drdy():
            raise AdcError(f"ads1256: self-calibration did not end within "
                           f"{self.cfg.drdy_timeout_s:g} s")
        log.info("ads1256: set up (STATUS 0x%02X, ADCON 0x%02X, DRATE 0x%02X), calibrated",
                 want[0], want[2], want[3])

    # -- conversion --------------------------------------------------------------------
    def scan(self) -> AdcSample | None:
        """One pass over every channel (Figure 19 cycling); the sample, or None if a
        DRDY timed out or a conversion was not restarted (counted, not raised)."""
        c = self.counters
        c.scans += 1
        cfg, ains = self.cfg, self._ains
        n = len(ains)
        values = [0.0] * n
        if not self._mux_at_first:  # after an abandoned scan: restart on the first channel
            self._xfer([WREG | REG_MUX, 0, mux_register(ains[0])])
            self._xfer([SYNC])
            self._sleep_ns(self._t11_ns)
            self._xfer([WAKEUP])
            self._mux_at_first = True
        # the conversion running is of ains[0] (set by the previous scan or the set-up);
        # each step stops the conversions, switches the MUX to the next channel, restarts,
        # then reads the data of the conversion that completed (datasheet Figure 19)
        for i in range(n):
            if not self.wait_drdy():
                c.drdy_timeouts += 1
                self._mux_at_first = i == 0
                return None
            self._xfer([SYNC])   # first: no conversion ends while the MUX changes
            self._xfer([WREG | REG_MUX, 0, mux_register(ains[(i + 1) % n])])
            self._sleep_ns(self._t11_ns)
            self._xfer([WAKEUP])
            restarted = not self._drdy_low()
            data = self._xfer([RDATA], 3)
            if not restarted:
                c.unsettled += 1
                self._mux_at_first = False
                return None
            values[i] = code_to_mv(decode_code(*data), cfg.vref_mv, cfg.pga_gain)
        c.samples += 1
        sample = AdcSample(self._now_ns(), tuple(values))
        self._rate.note(sample.t_ns)
        self._last_two = (self._last_two[1], sample)  # one assignment: safe across threads
        try:
            os.write(self._wake_w, b"\0")
        except (BlockingIOError, OSError):
            pass  # the pipe is full (nobody read it for a while) or closed: it is readable
        return sample

    def read(self, now_ns: int) -> AdcSample | None:
        """The newest complete scan taken at or before ``now_ns`` (its time is when it
        completed; one finished while the reading tick ran is left for the next read);
        consumes :attr:`arrival_fd`'s readiness."""
        try:
            while os.read(self._wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        prev, latest = self._last_two
        if latest is not None and latest.t_ns > now_ns:
            return prev
        return latest

    def next_sample_ns(self, after_ns: int) -> int | None:
        """The time of a finished scan :meth:`read` did not serve yet (taken after
        ``after_ns``), or None: a scan still to come is signalled by :attr:`arrival_fd`."""
        latest = self._last_two[1]
        return latest.t_ns if latest is not None and latest.t_ns > after_ns else None

    @property
    def arrival_fd(self) -> int:
        """The read end of the scan thread's pipe (readable once a sample is published)."""
        return self._wake_r

    # -- the device ------------------------------------------------------------------------
    def start(self) -> None:
        """Scan in a background thread, one scan every ``scan_period_ns`` (back to back
        with 0); the controller's read() takes the newest sample."""
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="ads1256", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        period = self._scan_period_ns
        due = self._now_ns()
        while self._running:
            if period:
                wait_ns = due - self._now_ns()
                if wait_ns > 0:
                    time.sleep(wait_ns / 1e9)
                due = max(due + period, self._now_ns())  # late: the next one a period on
                self._mux_at_first = False  # restart the first conversion: a fresh value
            if self.scan() is None:
                time.sleep(0.001)

    def _release(self) -> None:
        """Stop scanning (the thread joined, at most 1 s), then close spidev and release
        the GPIO lines (an OSError of either is ignored: the device may be gone)."""
        self._running = False
        if self._thread is not None:
            self._thread.join(1.0)
            self._thread = None
        for release in (self._spi.close, self._gpio.release):
            try:
                release()
            except OSError:
                pass
        os.close(self._wake_r)
        os.close(self._wake_w)

    def figures(self) -> dict[str, float]:
        """The counters (counts) and ``sample_rate_hz`` (module docstring)."""
        return {**self.counters.as_dict(), "sample_rate_hz": self._rate.hz}

    @classmethod
    def from_options(cls, options: AdcOptions) -> Self:
        """The vehicle file's ``adc_driver.ads1256`` board, opened (:meth:`open_device`).

        Raises:
            ConfigError: the vehicle file has no ``adc_driver.ads1256`` section.
            AdcError: as :meth:`open_device`.
        """
        v = options.vehicle
        if v.adc_driver.ads1256 is None:
            raise ConfigError(options.vehicle_file, "adc_driver.ads1256",
                              "missing: the vehicle file has no ADS1256 section (--adc ads1256)")
        return cls.open_device(v.adc_driver.ads1256, v.channels, options.clock,
                               scan_period_ns=NS_PER_S // v.intent.rate_hz)

    @classmethod
    def open_device(cls, cfg: Ads1256Config, channels: Sequence[str], clock: Clock, *,
                    scan_period_ns: int = 0) -> Self:
        """Open spidev and the GPIO lines, set the chip up, start scanning (one scan every
        ``scan_period_ns``; 0: back to back).

        Raises:
            AdcError: a package is missing, the device cannot be opened, or the chip
                does not answer (one line naming the device).
        """
        try:
            import gpiod
            import spidev
            from gpiod.line import Direction, Value
        except ImportError as err:
            raise AdcError(f"ads1256: the {err.name or 'spidev/gpiod'} package is not "
                           "installed (pip install 'qolo-hil[vehicle]')") from None
        dev = f"/dev/spidev{cfg.spi_bus}.{cfg.spi_device}"
        try:
            spi = spidev.SpiDev()
            spi.open(cfg.spi_bus, cfg.spi_device)
            spi.max_speed_hz = cfg.spi_max_speed_hz
            spi.mode = 0b01
            spi.no_cs = True
        except OSError as err:
            raise AdcError(f"ads1256: cannot open {dev}: {err}") from None
        outputs = [x for x in (cfg.cs_line, cfg.reset_line) if x is not None]
        try:
            req = gpiod.request_lines(cfg.gpio_chip, consumer="qolo-controller", config={
                cfg.drdy_line: gpiod.LineSettings(direction=Direction.INPUT),
                tuple(outputs): gpiod.LineSettings(direction=Direction.OUTPUT,
                                                   output_value=Value.ACTIVE)})
        except (OSError, ValueError) as err:
            spi.close()
            raise AdcError(f"ads1256: cannot request GPIO lines on {cfg.gpio_chip}: {err}"
                           ) from None

        def sleep_ns(ns: int) -> None:
            end = time.perf_counter_ns() + ns
            while time.perf_counter_ns() < end:
                pass

        adc = cls(cfg, channels, spi, req, Value.INACTIVE, Value.ACTIVE, clock.now_ns, sleep_ns,
                  scan_period_ns)
        try:
            adc.setup()
        except AdcError:
            adc.close()
            raise
        adc.start()
        return adc


__all__ = ["Ads1256Adc", "Ads1256Counters", "code_to_mv", "decode_code", "setup_transactions"]
