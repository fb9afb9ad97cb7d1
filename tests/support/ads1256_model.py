"""The ADS1256 chip model the driver's unit tests run against: the bench's own model
(:mod:`hil.sim.pins.ads1256`, written from the datasheet), under the names the tests use."""

from __future__ import annotations

from hil.sim.pins.ads1256 import Ads1256Model, Value
from hil.sim.pins.ads1256 import ModelLineRequest as FakeLineRequest
from hil.sim.pins.ads1256 import ModelSpiDev as FakeSpiDev

__all__ = ["Ads1256Model", "FakeLineRequest", "FakeSpiDev", "Value"]
