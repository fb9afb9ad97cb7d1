"""The analog path model: gain, offset, crosstalk, the RC step, the pin faults."""

from __future__ import annotations

import math

import pytest

from hil.sim.pins.analog import AnalogPath, PinFault
from hil.sim.pins.config import AnalogPathConfig, ChannelAnalog

TAU_S = 1e-4
NS = 1_000_000_000


def path(**kw) -> AnalogPath:
    quiet = ChannelAnalog(noise_mv_rms=0.0)
    return AnalogPath(AnalogPathConfig(default=quiet, rc_tau_s=TAU_S, **kw))


def test_rc_step_reaches_63_percent_at_tau() -> None:
    p = path(crosstalk=0.0)
    p.set_dac(0, [1000.0] + [0.0] * 7)
    assert p.settled_mv(0, round(TAU_S * NS)) == pytest.approx(1000 * (1 - math.exp(-1)))
    assert p.settled_mv(0, round(20 * TAU_S * NS)) == pytest.approx(1000.0)


def test_gain_offset_and_crosstalk() -> None:
    p = AnalogPath(AnalogPathConfig(
        default=ChannelAnalog(noise_mv_rms=0.0), crosstalk=0.001,
        channels={3: ChannelAnalog(gain=1.01, offset_mv=-2.0, noise_mv_rms=0.0)}))
    p.set_dac(0, [0.0, 0.0, 1000.0, 2000.0, 3000.0, 0.0, 0.0, 0.0])
    far = NS
    assert p.settled_mv(3, far) == pytest.approx(1.01 * 2000 - 2 + 0.001 * 4000)
    assert p.settled_mv(6, far) == pytest.approx(0.0)


def test_noise_has_its_sigma() -> None:
    p = AnalogPath(AnalogPathConfig(default=ChannelAnalog(noise_mv_rms=0.5)))
    p.set_dac(0, [1000.0] * 8)
    xs = [p.pin_mv(1, NS + k) for k in range(4000)]
    mean = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / len(xs))
    assert sd == pytest.approx(0.5, rel=0.1)


def test_pin_faults() -> None:
    p = path()
    p.set_dac(0, [1000.0] * 8)
    p.set_fault(NS, 0, PinFault.SHORT_GROUND)
    p.set_fault(NS, 1, PinFault.SHORT_REFERENCE)
    p.set_fault(NS, 2, PinFault.OPEN)
    t = NS + 1
    assert p.settled_mv(0, t) == 0.0 and p.settled_mv(1, t) == 5000.0
    # an open input is pulled up to the rail by the wiring's pull-up, slowly
    tau_open_ns = round(AnalogPathConfig().open_tau_s * NS)
    assert p.settled_mv(2, NS + tau_open_ns) == pytest.approx(1000 + 4000 * (1 - math.exp(-1)),
                                                              rel=1e-3)
    p.set_fault(2 * NS, 0, PinFault.NONE)
    assert p.settled_mv(0, 3 * NS) == pytest.approx(1000.0 + 2 * 1e-4 * 1000, rel=1e-3)
