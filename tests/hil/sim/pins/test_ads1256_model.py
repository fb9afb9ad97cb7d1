"""The ADS1256 model on a wall clock (the --stimulus dac device): its DRDY wait is never
negative, conversions sample their input when they complete."""

from __future__ import annotations

import random

from hil.sim.pins.ads1256 import T18_MS, Ads1256Model

#: the clock moves on by up to this much at every read (a third of a conversion)
STEP_MAX_NS = 3_000_000


def test_wait_until_drdy_is_never_negative() -> None:
    rng = random.Random(7)
    t = [0]

    def clock() -> int:   # irregular: the thread may be preempted anywhere
        t[0] += rng.randrange(STEP_MAX_NS)
        return t[0]

    chip = Ads1256Model(clock_ns=clock)
    chip.cs(True)
    chip.write([0x0F])         # SDATAC: RDATA is heard
    chip.write([0x53, 0x00, 0x82])   # WREG DRATE: 100 SPS, a conversion every 10 ms
    chip.cs(False)
    waits = []
    for _ in range(200):
        w = chip.ns_until_drdy()
        assert w is None or w >= 0
        waits.append(w)
        chip.cs(True)
        chip.write([0x01])     # RDATA: DRDY high again until the next conversion
        chip.read(3)
        chip.cs(False)
    assert any(w for w in waits)


def test_conversion_samples_at_its_completion() -> None:
    seen: list[tuple[int, float]] = []
    # the reset MUX is AIN0 - AIN1: AIN0 rises 1 mV per ms, AIN1 at 0 V
    chip = Ads1256Model(pin_mv=lambda ain, t_ns: t_ns / 1e6 if ain == 0 else 0.0,
                        on_data=lambda t, ain, code, mv: seen.append((t, mv)))
    chip.advance(round(T18_MS[30000] * 1e6) + 1)
    chip.cs(True)
    chip.write([0x0F, 0x01])   # SDATAC, RDATA
    chip.cs(False)
    t_read, mv = seen[-1]
    assert abs(mv - T18_MS[30000]) < 1e-6   # the conversion at t18 saw the input at t18
    assert t_read > T18_MS[30000] * 1e6
