"""A CiA 402 drive simulator built on canopen's own ``LocalNode``, per CiA 301 and CiA 402.

- :mod:`~hil.sim.cia402.drive`: :class:`SimulatedCia402Drive`, one drive (canopen's
  dictionary, SDO server, heartbeat and EMCY producers, plus what a drive does
  around them);
- :mod:`~hil.sim.cia402.nmt`: its NMT slave (states, boot-up, resets, what each
  state serves);
- :mod:`~hil.sim.cia402.pdo`: PDO mapping checks and the PDOs it runs;
- :mod:`~hil.sim.cia402.power`: the power state machine (command coding, transitions,
  statusword);
- :mod:`~hil.sim.cia402.stage`: the power stage and motor (option codes, velocity,
  the statusword's mode-specific bits);
- :mod:`~hil.sim.cia402.errors`: active errors, 1001h and 603Fh;
- :mod:`~hil.sim.cia402.faults`: the fault kinds it takes;
- :mod:`~hil.sim.cia402.sim_bus`: :class:`SimTimeBus`, canopen's bus in simulated time;
- :mod:`~hil.sim.cia402.pair`: :class:`Cia402SimPair`, the vehicle's two drives on one
  bus (the :class:`~hil.sim.base.SimPairABC` of ``cia402``).

No wall clock is read; a run is deterministic for a seed. ``hil drive-sim --protocol
cia402`` runs a pair as its own process.
"""

from __future__ import annotations

from hil.sim.cia402.drive import SimulatedCia402Drive
from hil.sim.cia402.errors import EMCY_DEFAULT, EMCY_RPDO_TIMEOUT
from hil.sim.cia402.faults import FAULT_PARAMS, Cia402SimCounters
from hil.sim.cia402.pair import Cia402SimPair
from hil.sim.cia402.sim_bus import SimTimeBus
from hil.sim.faults import FaultKind

__all__ = ["EMCY_DEFAULT", "EMCY_RPDO_TIMEOUT", "FAULT_PARAMS", "Cia402SimCounters",
           "Cia402SimPair", "FaultKind", "SimTimeBus", "SimulatedCia402Drive"]
