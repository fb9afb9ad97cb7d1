"""The drive simulators' registry (hil/sim/registry.py): the one registry shape of the
project, keyed by ``drive.protocol``; an unknown protocol refused in one line listing the
simulated ones, a simulator added only by an entry point found and built."""

from __future__ import annotations

from importlib import metadata
from typing import Any

import pytest

from firmware_bridge.errors import ConfigError
from hil.sim.odrive import DriveSimPair
from hil.sim.registry import SIM_PAIRS, sim_pair_class


def test_the_built_in_simulators_are_the_drive_protocols() -> None:
    assert SIM_PAIRS.names() == ("cia402", "odrive_can_simple")
    assert sim_pair_class("odrive_can_simple") is DriveSimPair


def test_an_unknown_protocol_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigError) as err:
        sim_pair_class("speedlink")
    text = str(err.value)
    assert "\n" not in text and "speedlink" in text
    assert "expected one of: cia402, odrive_can_simple" in text


def test_a_simulator_added_by_an_entry_point_is_found(monkeypatch: pytest.MonkeyPatch) -> None:
    real = metadata.entry_points

    def entry_points(**kw: Any) -> Any:
        if kw.get("group") == "qolo_hil.drive_simulators":
            return metadata.EntryPoints([metadata.EntryPoint(
                "speedlink", "hil.sim.odrive:DriveSimPair", "qolo_hil.drive_simulators")])
        return real(**kw)

    monkeypatch.setattr(metadata, "entry_points", entry_points)
    assert "speedlink" in SIM_PAIRS.names()
    assert sim_pair_class("speedlink") is DriveSimPair


def test_an_entry_that_is_no_simulated_pair_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    real = metadata.entry_points

    def entry_points(**kw: Any) -> Any:
        if kw.get("group") == "qolo_hil.drive_simulators":
            return metadata.EntryPoints([metadata.EntryPoint(
                "plant", "hil.sim.plant:Plant", "qolo_hil.drive_simulators")])
        return real(**kw)

    monkeypatch.setattr(metadata, "entry_points", entry_points)
    with pytest.raises(ConfigError, match="is not a SimPairABC"):
        sim_pair_class("plant")
