"""The fault kinds a simulated CiA 402 drive takes, their parameters, and its counters.

Beside the common kinds (:data:`hil.sim.faults.COMMON_PARAMS`; ``no_feedback`` drops
the TPDOs): ``error`` [emcy_code] (an EMCY and Fault), ``heartbeat_stop``,
``stay_disabled`` (Shutdown ignored in Switch on disabled), ``sdo_abort`` [index,
code] (SDO writes to that object aborted), ``wrong_mode`` [mode] (the drive is in
this mode of operation and ignores 6060h writes: 6061h shows it), ``rpdo_loss`` (the
drive receives none of its RPDOs: its RPDO deadline passes) and ``nmt_reset``
[command] (a third node on the bus sends the drive NMT reset node or reset
communication, once, when injected).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from hil.sim.base import SimCounters
from hil.sim.cia402.errors import EMCY_DEFAULT, EMCY_RPDO_TIMEOUT
from hil.sim.faults import COMMON_PARAMS, FaultKind, NoParams


class ErrorParams(NoParams):
    """``error``: this EMCY code is sent, the drive enters Fault (velocity coasts)."""

    emcy_code: int = Field(EMCY_DEFAULT, gt=0, le=0xFFFF)


class AbortParams(NoParams):
    """``sdo_abort``: SDO writes to ``index`` are aborted with ``code``."""

    index: int = Field(0x6060, ge=0, le=0xFFFF)
    code: int = Field(0x06090030, gt=0, le=0xFFFFFFFF)   # value range exceeded


class ModeParams(NoParams):
    """``wrong_mode``: the drive's mode of operation (6061h), whatever 6060h says
    (CiA 402 codes: 1 profile position, 3 profile velocity, 8 cyclic synchronous
    position, 9 cyclic synchronous velocity, ...)."""

    mode: int = Field(1, ge=-128, le=127)


class NmtResetParams(NoParams):
    """``nmt_reset``: the NMT command a third node sends the drive."""

    command: Literal["reset_node", "reset_communication"] = "reset_node"

    @property
    def command_code(self) -> int:
        """The NMT command specifier (CiA 301: 81h reset node, 82h reset communication)."""
        return 0x81 if self.command == "reset_node" else 0x82


#: the fault kinds a CiA 402 drive takes
FAULT_PARAMS: dict[FaultKind, type[NoParams]] = {
    **COMMON_PARAMS, FaultKind.ERROR: ErrorParams, FaultKind.HEARTBEAT_STOP: NoParams,
    FaultKind.STAY_DISABLED: NoParams, FaultKind.SDO_ABORT: AbortParams,
    FaultKind.WRONG_MODE: ModeParams, FaultKind.RPDO_LOSS: NoParams,
    FaultKind.NMT_RESET: NmtResetParams,
}


@dataclass(slots=True)
class Cia402SimCounters(SimCounters):
    """:class:`~hil.sim.base.SimCounters` (``rx_frames``: handed to the drive) plus EMCY."""

    emcy_sent: int = 0


__all__ = ["EMCY_DEFAULT", "EMCY_RPDO_TIMEOUT", "FAULT_PARAMS", "AbortParams",
           "Cia402SimCounters", "ErrorParams", "ModeParams", "NmtResetParams"]
