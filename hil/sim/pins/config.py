"""The ``stimulus:`` section of the bench config (``--bench-config``): the DAC, the analog
path from its outputs to the ADC's inputs, and the stimulus calibration
(docs/hil-wiring.md). Defaults are the documented wiring: a DAC8568 on its internal
2.5 V reference (0..5 V out), output n wired through a unity buffer and an RC filter
to ADS1256 input AINn.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from firmware_bridge.config.strict import Name, Strict

#: DAC8568 / AD5668: 8 channels of 16 bits
DAC_CHANNELS = 8
DAC_CODES = 1 << 16
#: both chips' SPI clock limit (datasheets: f_SCLK max 50 MHz)
DAC_SCLK_MAX_HZ = 50_000_000
#: the output amplifier's gain (VOUT = gain · VREF · code / 2^16)
DAC_OUTPUT_GAIN = 2
#: the internal reference, mV (DAC8568; AD5668-2/-3)
DAC_INTERNAL_VREF_MV = 2500.0
#: an external reference at most AVDD / 2 (AVDD at most 5.5 V), mV
DAC_EXTERNAL_VREF_MAX_MV = 2750.0
#: ADS1256 inputs AIN0..7
ADC_INPUTS = 8

DacChannel = Annotated[int, Field(ge=0, le=DAC_CHANNELS - 1)]
AdcInput = Annotated[int, Field(ge=0, le=ADC_INPUTS - 1)]
Code = Annotated[int, Field(ge=0, le=DAC_CODES - 1)]
Millivolts = Annotated[float, Field(ge=-10_000.0, le=10_000.0, allow_inf_nan=False)]


class DacConfig(Strict):
    """The bench's DAC (``hil bench --stimulus dac`` opens it through spidev)."""

    chip: Literal["dac8568", "ad5668"] = "dac8568"
    spi_bus: Annotated[int, Field(ge=0, le=255)] = 0
    spi_device: Annotated[int, Field(ge=0, le=255)] = 1
    spi_max_speed_hz: Annotated[int, Field(gt=0)] = 10_000_000
    """SPI clock, Hz (at most 50 MHz, both datasheets)"""
    internal_reference: bool = True
    """True: the chip's 2.5 V reference, powered up at set-up; False: ``vref_mv`` on VREF"""
    vref_mv: Annotated[float, Field(gt=0, le=DAC_EXTERNAL_VREF_MAX_MV, allow_inf_nan=False)] = (
        DAC_INTERNAL_VREF_MV)
    """the reference, mV (with the internal one: 2500)"""
    zero_code_error_mv: Annotated[float, Field(ge=0, le=10.0, allow_inf_nan=False)] = 1.0
    """the output at code 0, mV (datasheet typical; the amplifier does not reach 0 V)"""
    code_min: Code = 0
    code_max: Code = DAC_CODES - 1
    """the codes the bench may write (a narrower range protects the ADC's inputs)"""
    wiring: dict[DacChannel, AdcInput] = Field(
        default_factory=lambda: {n: n for n in range(DAC_CHANNELS)})
    """DAC output -> the ADS1256 input it drives (default: output n -> AINn)"""

    @model_validator(mode="after")
    def _hardware(self) -> DacConfig:
        if self.spi_max_speed_hz > DAC_SCLK_MAX_HZ:
            raise ValueError(f"spi_max_speed_hz: at most {DAC_SCLK_MAX_HZ} (the {self.chip}'s "
                             f"SCLK limit), got {self.spi_max_speed_hz}")
        if self.code_min >= self.code_max:
            raise ValueError(f"code_min: must be below code_max ({self.code_max}), "
                             f"got {self.code_min}")
        if self.internal_reference and self.vref_mv != DAC_INTERNAL_VREF_MV:
            raise ValueError(f"vref_mv: the internal reference is {DAC_INTERNAL_VREF_MV:g} mV "
                             "(set internal_reference: false for an external one)")
        ains = list(self.wiring.values())
        if len(set(ains)) != len(ains):
            raise ValueError("wiring: two DAC outputs drive the same ADC input")
        return self

    @property
    def full_scale_mv(self) -> float:
        """The output at the top code 2^16, mV (gain · VREF)."""
        return DAC_OUTPUT_GAIN * self.vref_mv


class ChannelAnalog(Strict):
    """One channel's path from the DAC output to the ADC pin: gain and offset of the
    buffer, white noise at the pin."""

    gain: Annotated[float, Field(ge=0.5, le=1.5, allow_inf_nan=False)] = 1.0
    offset_mv: Annotated[float, Field(ge=-100.0, le=100.0, allow_inf_nan=False)] = 0.0
    noise_mv_rms: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = 0.02
    swing_max_mv: Annotated[float, Field(gt=0, le=5500.0, allow_inf_nan=False)] = 5000.0
    """the buffer's output cannot rise above this, mV (a rail-to-rail buffer: the rail)"""


class AnalogPathConfig(Strict):
    """The analog path model (:mod:`hil.sim.pins.analog`)."""

    default: ChannelAnalog = Field(default_factory=ChannelAnalog)
    channels: dict[AdcInput, ChannelAnalog] = Field(default_factory=dict)
    """per ADC input, in place of ``default``"""
    rc_tau_s: Annotated[float, Field(gt=0, le=0.01, allow_inf_nan=False)] = 1e-4
    """the anti-alias RC low-pass before each input (1 kΩ · 100 nF), s"""
    crosstalk: Annotated[float, Field(ge=0, le=0.01, allow_inf_nan=False)] = 1e-5
    """fraction of each neighbouring input's voltage coupled into an input (DAC8568 DC
    crosstalk: about a quarter LSB of a full-scale step)"""
    rail_mv: Annotated[float, Field(gt=0, le=5500.0, allow_inf_nan=False)] = 5000.0
    """the 5 V rail: a channel shorted to the reference sits here, an open one is pulled
    up to it (the open-wire pull-up of the documented wiring), mV"""
    open_tau_s: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] = 0.01
    """an open input rises to the rail with this time constant (1 MΩ · 10 nF), s"""
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    """the noise generator's seed"""

    def of(self, ain: int) -> ChannelAnalog:
        """Input ``ain``'s parameters."""
        return self.channels.get(ain, self.default)


class Correction(Strict):
    """A channel's stimulus correction (``hil bench calibrate-stimulus`` fits it): the
    bench writes the code of ``(scripted − offset_mv) / gain``."""

    gain: Annotated[float, Field(ge=0.5, le=1.5, allow_inf_nan=False)] = 1.0
    offset_mv: Millivolts = 0.0


class CalibrationParams(Strict):
    """``hil calibrate-stimulus``: the levels it steps the DAC through and what it refuses."""

    levels_mv: list[Annotated[float, Field(gt=0, le=5000.0, allow_inf_nan=False)]] = Field(
        default_factory=lambda: [250.0, 1000.0, 2000.0, 3000.0, 4000.0, 4750.0],
        min_length=3, max_length=64)
    """the DAC's ideal outputs, mV (above 0: the zero-code error is not linear)"""
    scans_per_level: Annotated[int, Field(ge=1, le=10_000)] = 20
    """scans at each level (their median is the reading)"""
    settle_s: Annotated[float, Field(gt=0, le=10.0, allow_inf_nan=False)] = 0.01
    """after each step, wait this long (s) before the scans"""
    max_residual_mv: Annotated[float, Field(gt=0, le=1000.0, allow_inf_nan=False)] = 5.0
    """a channel whose readings leave the fitted line by more than this is non-linear"""
    rail_margin_mv: Annotated[float, Field(gt=0, le=1000.0, allow_inf_nan=False)] = 50.0
    """every reading within this of the rail (of 0 V): open or shorted to the reference
    (shorted to ground)"""
    readback_timeout_s: Annotated[float, Field(gt=0, le=60.0, allow_inf_nan=False)] = 10.0
    """``--read-back program``: the program's next ADC debug sample must come within this
    (s; the first one: from the program's start, its imports and the drives' start-up)"""
    readback_poll_s: Annotated[float, Field(gt=0, le=0.1, allow_inf_nan=False)] = 0.002
    """``--read-back program``: how often the bench looks for a new debug sample, s"""


class StimulusParams(Strict):
    """``stimulus:``: the DAC, the analog path and the per-channel correction."""

    dac: DacConfig = Field(default_factory=DacConfig)
    analog: AnalogPathConfig = Field(default_factory=AnalogPathConfig)
    correction: dict[Name, Correction] = Field(default_factory=dict)
    """per vehicle channel (missing: none)"""
    watchdog_tolerance_mv: Annotated[float, Field(gt=0, le=1000.0, allow_inf_nan=False)] = 20.0
    """the stimulus watchdog: a conversion further than this from what the bench wrote
    (its code through the fitted transfer), mV, ..."""
    watchdog_s: Annotated[float, Field(gt=0, le=10.0, allow_inf_nan=False)] = 0.15
    """... on one channel for this long (s) stops the run: the stimulus is not arriving
    (longer than the program's own detection of a pin fault: an open input takes about
    60 ms to saturate)"""
    settle_s: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] = 0.002
    """the watchdog judges conversions at least this long (s) after a DAC update"""
    calibration: CalibrationParams = Field(default_factory=CalibrationParams)


__all__ = ["ADC_INPUTS", "DAC_CHANNELS", "DAC_CODES", "DAC_INTERNAL_VREF_MV", "DAC_OUTPUT_GAIN",
           "DAC_SCLK_MAX_HZ", "AnalogPathConfig", "CalibrationParams", "ChannelAnalog",
           "Correction", "DacConfig", "StimulusParams"]
