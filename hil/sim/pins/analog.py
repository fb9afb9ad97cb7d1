"""The analog path from the DAC's outputs to the ADS1256's inputs (docs/hil-wiring.md):
per input a buffer of gain ``g`` and offset ``o``, crosstalk ``k`` from the two
neighbouring inputs, an RC low-pass of time constant τ, white noise of σ at the pin:

    target_i = min(g_i · dac_i + o_i + k · (dac_{i−1} + dac_{i+1}), swing_i)
    v_i(t)   = target_i + (v_i(t_u) − target_i) · exp(−(t − t_u) / τ)     (exact for a DAC
               that holds its outputs between updates at t_u)
    pin_i(t) = v_i(t) + N(0, σ_i)

Pin faults replace an input's path: ``open`` (the wire to the buffer broken: the
wiring's open-wire pull-up takes the pin to the rail with ``open_tau_s``),
``short_ground`` (0 V), ``short_reference`` (the rail). Pure: times are arguments (ns).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

import numpy as np

from hil.sim.pins.config import ADC_INPUTS, AnalogPathConfig

NS_PER_S = 1_000_000_000


class PinFault(enum.IntEnum):
    """What is wrong at an ADC input (0: nothing)."""

    NONE = 0
    OPEN = 1
    SHORT_GROUND = 2
    SHORT_REFERENCE = 3


class AnalogPath:
    """The eight inputs' paths (module docstring); ``rng`` draws the noise."""

    def __init__(self, cfg: AnalogPathConfig, rng: np.random.Generator | None = None) -> None:
        self.cfg = cfg
        self._rng = rng or np.random.default_rng(cfg.seed)
        chans = [cfg.of(ain) for ain in range(ADC_INPUTS)]
        self._gain = [c.gain for c in chans]
        self._offset = [c.offset_mv for c in chans]
        self._sigma = [c.noise_mv_rms for c in chans]
        self._swing = [c.swing_max_mv for c in chans]
        self._dac = [0.0] * ADC_INPUTS
        self._v = [0.0] * ADC_INPUTS          # the filter's state at _t
        self._t = [0] * ADC_INPUTS
        self.faults = [PinFault.NONE] * ADC_INPUTS

    def target_mv(self, ain: int) -> float:
        """Where input ``ain`` settles with the DAC outputs held, mV."""
        f = self.faults[ain]
        if f in (PinFault.OPEN, PinFault.SHORT_REFERENCE):
            return self.cfg.rail_mv
        if f == PinFault.SHORT_GROUND:
            return 0.0
        left = self._dac[ain - 1] if ain > 0 else 0.0
        right = self._dac[ain + 1] if ain + 1 < ADC_INPUTS else 0.0
        return min(self._gain[ain] * self._dac[ain] + self._offset[ain]
                   + self.cfg.crosstalk * (left + right), self._swing[ain])

    def _tau_s(self, ain: int) -> float:
        return self.cfg.open_tau_s if self.faults[ain] == PinFault.OPEN else self.cfg.rc_tau_s

    def _settle(self, ain: int, t_ns: int) -> None:
        """The filter's state moved on to ``t_ns`` (never back)."""
        dt_ns = t_ns - self._t[ain]
        if dt_ns <= 0:
            return
        f = self.faults[ain]
        target = self.target_mv(ain)
        if f in (PinFault.SHORT_GROUND, PinFault.SHORT_REFERENCE):
            self._v[ain] = target          # a hard short: no time constant
        else:
            decay = math.exp(-dt_ns / NS_PER_S / self._tau_s(ain))
            self._v[ain] = target + (self._v[ain] - target) * decay
        self._t[ain] = t_ns

    def set_dac(self, t_ns: int, dac_mv: Sequence[float]) -> None:
        """The DAC outputs driving inputs 0..7 changed to ``dac_mv`` (mV) at ``t_ns``."""
        for ain in range(ADC_INPUTS):
            self._settle(ain, t_ns)
        self._dac = [float(x) for x in dac_mv]

    def set_fault(self, t_ns: int, ain: int, fault: PinFault) -> None:
        """Input ``ain``'s fault from ``t_ns`` on (``PinFault.NONE``: repaired)."""
        self._settle(ain, t_ns)
        self.faults[ain] = fault

    def settled_mv(self, ain: int, t_ns: int) -> float:
        """Input ``ain``'s voltage at ``t_ns`` without the noise, mV."""
        self._settle(ain, t_ns)
        return self._v[ain]

    def pin_mv(self, ain: int, t_ns: int) -> float:
        """Input ``ain``'s voltage at ``t_ns`` as the ADC samples it (with noise), mV."""
        v = self.settled_mv(ain, t_ns)
        sigma = self._sigma[ain]
        return v + float(self._rng.normal(0.0, sigma)) if sigma > 0 else v


__all__ = ["AnalogPath", "PinFault"]
