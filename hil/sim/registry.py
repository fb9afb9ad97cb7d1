"""The drive simulators by protocol name, imported only when chosen.

:data:`SIM_PAIRS` is a :class:`firmware_bridge.registry.Registry` (the one registry
shape of the project, after python-can's interface registry): a vehicle's
``drive.protocol`` -> ``"module:Class"`` of its :class:`~hil.sim.base.SimPairABC`,
extended by the entry-point group ``qolo_hil.drive_simulators`` (a package that adds
a drive protocol adds its simulator with one more line). A module is imported only
when its protocol is chosen (the CiA 402 simulator pulls in canopen); a protocol
without a simulator, or one whose module cannot be imported, fails only then, with a
one-line :class:`~firmware_bridge.errors.ConfigError`.
"""

from __future__ import annotations

import can
import numpy as np

from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from firmware_bridge.registry import Registry
from hil.sim.base import SimPairABC
from hil.sim.params import SimDriveParams


def _load_error(message: str) -> ConfigError:
    return ConfigError("drive.protocol", "", message)


#: ``drive.protocol`` -> ``"module:Class"`` of its simulated pair
SIM_PAIRS: Registry[SimPairABC] = Registry(
    kind="drive simulator", option="drive.protocol", base=SimPairABC,
    builtin={"odrive_can_simple": "hil.sim.odrive:DriveSimPair",
             "cia402": "hil.sim.cia402:Cia402SimPair"},
    group="qolo_hil.drive_simulators", load_error=_load_error)


def sim_pair_class(protocol: str) -> type[SimPairABC]:
    """The simulated pair of a ``drive.protocol``, its module imported now.

    Raises:
        ConfigError: no simulator for that protocol (one line listing those there
            are), or its module cannot be imported or holds no ``SimPairABC``.
    """
    return SIM_PAIRS.load(protocol)


def make_sim_pair(bus: can.BusABC, vehicle: VehicleConfig, *, rng: np.random.Generator,
                  tick_rate_hz: int, params: SimDriveParams | None = None,
                  node_ids: tuple[int, int] | None = None) -> SimPairABC:
    """The two simulated drives speaking ``vehicle.drive.protocol`` on ``bus``
    (``tick_rate_hz``: the rate :meth:`~hil.sim.base.SimPairABC.tick` is called at, Hz).

    Raises:
        ConfigError: no simulator for the protocol, or the drives refuse the vehicle.
    """
    cls = sim_pair_class(vehicle.drive.protocol)
    return cls(bus, vehicle, rng=rng, tick_rate_hz=tick_rate_hz, params=params,
               node_ids=node_ids)


__all__ = ["SIM_PAIRS", "make_sim_pair", "sim_pair_class"]
