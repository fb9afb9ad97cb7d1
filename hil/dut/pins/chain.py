"""The emulated electrical chain of ``hil run --dut process --stimulus dac``:
scripted millivolts → the bench's DAC driver → the DAC8568 model → (shared memory) →
the analog path and the ADS1256 model in the program's process → the program's own
``--adc ads1256`` driver (docs/hil-wiring.md).

:class:`DacChain` owns the shared file and the stand-in packages' configuration
(:meth:`DacChain.program_env`), writes each scripted sample as DAC codes
(:meth:`DacChain.send`: the stimulus correction applied, the codes clipped to the
configured range), applies the pin faults, and after the run joins what the bench
scripted with what the ADC converted (:meth:`DacChain.table`, ``pins.csv``; the
``pins/<channel>/…`` series of the trace).
"""

from __future__ import annotations

import bisect
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_bridge.adc.ads1256 import code_to_mv
from firmware_bridge.config import Ads1256Config, VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.dut.pins.dac import DacDriver
from hil.dut.pins.sink import DacSink, dac_outputs
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import StimulusParams
from hil.sim.pins.dac8568 import Dac8568Model
from hil.sim.pins.device import pins_of_outputs
from hil.sim.pins.emulated import SHIM_DIR, EmulatedPins

NS_PER_S = 1_000_000_000
PINS_COLUMNS = ("t_s", "channel", "scripted_mv", "dac_code", "pin_mv", "read_mv")


def chain_vehicle(vehicle: VehicleConfig, file: str) -> Ads1256Config:
    """The vehicle's ADS1256 section (the program runs ``--adc ads1256``).

    Raises:
        ConfigError: the vehicle file has none, or a channel's input is not driven by a
            DAC output of the bench config's ``stimulus.dac.wiring``.
    """
    ads = vehicle.adc_driver.ads1256
    if ads is None:
        raise ConfigError(file, "adc_driver.ads1256",
                          "missing: --stimulus dac runs the program with --adc ads1256")
    return ads


@dataclass(frozen=True)
class Sent:
    """One scripted sample as the bench wrote it: monotonic ns, mV and codes per channel."""

    t_mono_ns: int
    scripted_mv: tuple[float, ...]
    codes: tuple[int, ...]


class DacChain:
    """The chain for one run (module docstring). ``vehicle``: the program's vehicle (its
    channels and ADS1256 section); ``params``: the bench config's ``stimulus:``."""

    def __init__(self, vehicle: VehicleConfig, params: StimulusParams, file: str) -> None:
        self.ads = chain_vehicle(vehicle, file)
        self.params = params
        self.channels = tuple(vehicle.channels)
        self._ain = [self.ads.channels[c] for c in self.channels]
        self._dac_ch = dac_outputs(vehicle, params, file)
        self._corr = [params.correction.get(c) for c in self.channels]
        self.pins = EmulatedPins(self.ads, params)
        self.shared = self.pins.shared
        self.config_path = self.pins.config_path
        self.chip = Dac8568Model(
            external_vref_mv=None if params.dac.internal_reference else params.dac.vref_mv,
            zero_code_error_mv=params.dac.zero_code_error_mv, clock_ns=time.monotonic_ns,
            on_output=self._on_output)
        self.dac = DacDriver(params.dac, self.chip)
        self.dac.setup()
        self.sink = DacSink(vehicle, params, file, self.dac)
        self.sent: list[Sent] = []
        self._sent_t: list[int] = []
        self._seen_reads = 0
        self._bad_since_ns: list[int | None] = [None] * len(self.channels)
        self._k_of_ain = {a: k for k, a in enumerate(self._ain)}

    def _on_output(self, t_ns: int, volts_mv: list[float]) -> None:
        self.shared.write_dac(t_ns, pins_of_outputs(self.params.dac.wiring, volts_mv))

    def program_env(self) -> dict[str, str]:
        """The program's environment: the stand-ins first on its path, their config."""
        return self.pins.env()

    def codes_of(self, scripted_mv: np.ndarray) -> list[int]:
        """The 8 DAC codes for one sample (channels in vehicle order, mV): each channel's
        correction undone first; outputs no channel uses stay at ``code_min``
        (:meth:`hil.dut.pins.sink.DacSink.codes_of`)."""
        return self.sink.codes_of(scripted_mv.tolist())

    def send(self, scripted_mv: np.ndarray, t_mono_ns: int) -> None:
        """Write one scripted sample (mV, vehicle channel order) to the DAC now (its time:
        when the write ended, on ``time.monotonic_ns``; ``t_mono_ns`` is when the bench's
        tick that sends it began)."""
        codes = self.codes_of(scripted_mv)
        self.dac.write_codes(codes)
        t_mono_ns = max(t_mono_ns, time.monotonic_ns())
        self.sent.append(Sent(t_mono_ns, tuple(float(x) for x in scripted_mv),
                              tuple(codes[d] for d in self._dac_ch)))
        self._sent_t.append(t_mono_ns)

    def expected_mv(self, k: int, code: int) -> float:
        """What channel ``k``'s input should read for DAC ``code``: the output (its
        zero-code error included) through the fitted transfer (the correction), mV."""
        out = max(self.dac.mv_of_code(code), self.params.dac.zero_code_error_mv)
        c = self._corr[k]
        return out if c is None else c.gain * out + c.offset_mv

    def watchdog(self) -> str | None:
        """The stimulus watchdog over the conversions read out since the last call: why the
        stimulus is not arriving (a channel off what the bench wrote by more than
        ``watchdog_tolerance_mv`` for ``watchdog_s``), or None. Conversions within
        ``settle_s`` of a DAC update are not judged."""
        p = self.params
        reads, self._seen_reads = self.shared.reads_since(self._seen_reads)
        settle_ns = round(p.settle_s * NS_PER_S)
        for r in reads:
            k = self._k_of_ain.get(int(r["ain"]))
            t = int(r["t_ns"])
            i = bisect.bisect_right(self._sent_t, t) - 1
            if k is None or i < 0 or t - self._sent_t[i] < settle_ns:
                continue
            code = self.sent[i].codes[k]
            got = code_to_mv(int(r["code"]), self.ads.vref_mv, self.ads.pga_gain)
            want = self.expected_mv(k, code)
            if abs(got - want) <= p.watchdog_tolerance_mv:
                self._bad_since_ns[k] = None
                continue
            since = self._bad_since_ns[k]
            if since is None:
                self._bad_since_ns[k] = t
            elif t - since >= p.watchdog_s * NS_PER_S:
                return (f"stimulus watchdog: {self.channels[k]} reads {got:.1f} mV, the DAC "
                        f"was set for {want:.1f} mV (code {code}), off by more than "
                        f"{p.watchdog_tolerance_mv:g} mV for {p.watchdog_s:g} s")
        return None

    # -- faults ------------------------------------------------------------------------
    def pin_fault(self, channel: str, fault: PinFault) -> None:
        """``channel``'s ADC input opened or shorted (``PinFault.NONE``: repaired)."""
        self.shared.write_fault(self._ain[self.channels.index(channel)], int(fault))

    def dac_frozen(self, frozen: bool) -> None:
        """The DAC stops (or resumes) updating its outputs."""
        self.chip.frozen = frozen

    def drdy_stuck(self, stuck: bool) -> None:
        """The ADC's DRDY held high (or released)."""
        self.shared.write_drdy_stuck(stuck)

    # -- after the run -------------------------------------------------------------------
    def table(self, t0_mono_ns: int) -> dict[str, np.ndarray]:
        """One row per conversion the program's driver read out: its time (s from
        ``t0_mono_ns``), the channel (index in vehicle order), the scripted value and the DAC
        code in force then, the voltage the ADC converted and the value it read (mV)."""
        reads = self.shared.reads()
        ain_to_k = {a: k for k, a in enumerate(self._ain)}
        keep = np.array([int(a) in ain_to_k for a in reads["ain"]], dtype=bool)
        reads = reads[keep]
        sent_t = np.array([s.t_mono_ns for s in self.sent], dtype=np.int64)
        idx = np.searchsorted(sent_t, reads["t_ns"], side="right") - 1
        k = np.array([ain_to_k[int(a)] for a in reads["ain"]], dtype=np.int64)
        scripted = np.full(len(reads), np.nan)
        code = np.full(len(reads), np.nan)
        for r in range(len(reads)):
            if idx[r] >= 0:
                scripted[r] = self.sent[idx[r]].scripted_mv[k[r]]
                code[r] = self.sent[idx[r]].codes[k[r]]
        read = np.array([code_to_mv(int(c), self.ads.vref_mv, self.ads.pga_gain)
                         for c in reads["code"]], dtype=np.float64)
        return {"t_s": (reads["t_ns"] - t0_mono_ns) / NS_PER_S, "channel": k.astype(np.float64),
                "scripted_mv": scripted, "dac_code": code, "pin_mv": reads["mv"].astype(np.float64),
                "read_mv": read}

    def close(self) -> None:
        """Remove the shared file and the config (safe to call twice)."""
        self.pins.close()


def scans(table: dict[str, np.ndarray], n_channels: int) -> tuple[np.ndarray, np.ndarray]:
    """The samples the program's driver published, rebuilt from :meth:`DacChain.table`:
    each run of ``n_channels`` reads in channel order is one scan (the driver's Figure 19
    cycle), timed at its last read (the driver stamps the sample when the scan ends).
    Returns (times s (S,), values mV (S, n_channels))."""
    ch = table["channel"].astype(np.int64)
    t_out: list[float] = []
    v_out: list[np.ndarray] = []
    i = 0
    while i + n_channels <= len(ch):
        if np.array_equal(ch[i:i + n_channels], np.arange(n_channels)):
            t_out.append(float(table["t_s"][i + n_channels - 1]))
            v_out.append(table["read_mv"][i:i + n_channels])
            i += n_channels
        else:
            i += 1
    values = np.array(v_out, dtype=np.float64).reshape(-1, n_channels)
    return np.array(t_out, dtype=np.float64), values


def write_pins_csv(table: dict[str, np.ndarray], channels: tuple[str, ...], path: Path) -> Path:
    """``pins.csv``: :meth:`DacChain.table` with the channel by name."""
    lines = [",".join(PINS_COLUMNS)]
    for r in range(len(table["t_s"])):
        lines.append(",".join([
            f"{table['t_s'][r]:.6f}", channels[int(table["channel"][r])],
            *(f"{table[c][r]:.4f}" for c in ("scripted_mv", "dac_code", "pin_mv", "read_mv"))]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


__all__ = ["PINS_COLUMNS", "SHIM_DIR", "DacChain", "Sent", "chain_vehicle", "scans",
           "write_pins_csv"]
