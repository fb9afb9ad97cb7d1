"""What the drive simulators can be made to do wrong: the fault kinds, their
parameters, and the timeline of a run's injections.

Every kind is named once here (:class:`FaultKind`); each protocol's simulator says
which kinds it takes and with which parameters (its ``FAULT_PARAMS`` table,
:class:`hil.sim.base.SimDriveABC`), because the same kind is one protocol's
error bits and another's emergency code. A timeline (:func:`fault_timeline`) turns
timed injections into the steps a run applies in time order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from firmware_bridge.errors import ConfigError


class FaultKind(StrEnum):
    """Injectable faults; parameters in brackets (per protocol: its ``FAULT_PARAMS``)."""

    SILENT = "silent"              # sends nothing, ignores every received frame
    ERROR = "error"                # [ODrive axis_error | CiA 402 emcy_code] the drive's error
    DROP = "drop"                  # [p] drop this fraction of received and sent frames
    CORRUPT = "corrupt"            # [p, mode=both|payload|length] corrupt sent frames
    NO_FEEDBACK = "no_feedback"    # no speed feedback (heartbeat kept)
    HEARTBEAT_STOP = "heartbeat_stop"   # CiA 402: the heartbeat producer stops (PDOs go on)
    STAY_DISABLED = "stay_disabled"     # CiA 402: ignores Shutdown (Switch on disabled)
    SDO_ABORT = "sdo_abort"        # CiA 402: [index, code] aborts SDO writes to that object
    WRONG_MODE = "wrong_mode"      # CiA 402: [mode] in this mode of operation, 6060h ignored
    RPDO_LOSS = "rpdo_loss"        # CiA 402: receives none of its RPDOs (its deadline passes)
    NMT_RESET = "nmt_reset"        # CiA 402: [command] a third node resets the drive (once)


class NoParams(BaseModel):
    """A fault without parameters (and the base of those with some)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class DropParams(NoParams):
    p: float = Field(ge=0, le=1)


class CorruptParams(NoParams):
    p: float = Field(ge=0, le=1)
    mode: Literal["both", "payload", "length"] = "both"


#: the kinds whose meaning is the same on every protocol, with their parameters
COMMON_PARAMS: dict[FaultKind, type[NoParams]] = {
    FaultKind.SILENT: NoParams, FaultKind.DROP: DropParams, FaultKind.CORRUPT: CorruptParams,
    FaultKind.NO_FEEDBACK: NoParams,
}


def kinds_of(table: Mapping[FaultKind, type[NoParams]]) -> tuple[FaultKind, ...]:
    """The kinds of a protocol's table, in :class:`FaultKind` order."""
    return tuple(k for k in FaultKind if k in table)


def fault_kind(table: Mapping[FaultKind, type[NoParams]], kind: FaultKind | str) -> FaultKind:
    """``kind`` as one of the table's kinds.

    Raises:
        ConfigError: not a kind of this table (the message lists them).
    """
    try:
        k = FaultKind(kind)
    except ValueError:
        k = None
    if k is None or k not in table:
        raise ConfigError("fault", str(kind), "one of " + ", ".join(kinds_of(table)))
    return k


def validate_fault(table: Mapping[FaultKind, type[NoParams]], kind: FaultKind | str,
                   params: Mapping[str, Any]) -> tuple[FaultKind, NoParams]:
    """The kind and its validated parameters.

    Raises:
        ConfigError: unknown kind, or a missing/unknown/out-of-range parameter
            (key ``<kind>.<parameter>``).
    """
    k = fault_kind(table, kind)
    try:
        return k, table[k](**params)
    except ValidationError as err:
        e = err.errors()[0]
        key = ".".join(str(x) for x in e["loc"])
        raise ConfigError("fault", f"{k}.{key}", e["msg"]) from err


@dataclass(frozen=True)
class TimedFault:
    """One injection of a run: ``kind`` with ``params`` on ``side`` (``left``, ``right``
    or ``both``) from ``t_s`` until ``until_s`` (s of run time; None: to the end);
    ``label`` names it in the run's events (a scenario's own fault name)."""

    t_s: float
    until_s: float | None
    label: str
    kind: str
    side: str
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FaultStep:
    """What a timeline does at ``t_s`` (s of run time): ``apply()``, described by ``text``."""

    t_s: float
    text: str
    apply: Callable[[], None]


def fault_timeline(faults: Sequence[TimedFault],
                   set_fault: Callable[..., None],
                   clear_fault: Callable[[str, str], None]) -> list[FaultStep]:
    """The steps of ``faults`` in time order (ties in the order given): an injection
    (``set_fault(kind, side, **params)``) at ``t_s``, a clearing (``clear_fault(kind,
    side)``) at ``until_s`` where given. Texts: ``"<label> injected (<side>)"`` and
    ``"<label> cleared (<side>)"``."""
    steps: list[FaultStep] = []
    for f in faults:
        def on(f: TimedFault = f) -> None:
            set_fault(f.kind, f.side, **f.params)

        def off(f: TimedFault = f) -> None:
            clear_fault(f.kind, f.side)
        steps.append(FaultStep(f.t_s, f"{f.label} injected ({f.side})", on))
        if f.until_s is not None:
            steps.append(FaultStep(f.until_s, f"{f.label} cleared ({f.side})", off))
    return sorted(steps, key=lambda s: s.t_s)


__all__ = ["COMMON_PARAMS", "CorruptParams", "DropParams", "FaultKind", "FaultStep", "NoParams",
           "TimedFault", "fault_kind", "fault_timeline", "kinds_of", "validate_fault"]
