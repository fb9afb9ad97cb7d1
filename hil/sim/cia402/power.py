"""The CiA 402 power drive state machine as the simulated drive follows it (no clock,
no I/O): the controlword's command, the transition it takes from each state, and the
statusword the drive reports.

The command coding and the transitions are CiA 402-2's (IEC 61800-7-201), restated
in docs/cia402.md with the sources read:

====================  ==========================  =====================================
command               controlword bits 7,3,2,1,0  transitions
====================  ==========================  =====================================
Shutdown              0 x 1 1 0                   2 (SOD→RTSO), 6 (SO→RTSO), 8 (OE→RTSO)
Switch on             0 0 1 1 1                   3 (RTSO→SO)
Switch on + enable    0 1 1 1 1                   3 + 4 (RTSO→OE at once)
Disable voltage       0 x x 0 x                   7 (RTSO), 9 (OE), 10 (SO), 12 (QSA) →SOD
Quick stop            0 x 0 1 x                   7 (RTSO→SOD), 10 (SO→SOD), 11 (OE→QSA)
Disable operation     0 0 1 1 1                   5 (OE→SO)
Enable operation      0 1 1 1 1                   4 (SO→OE), 16 (QSA→OE, 605Ah 5..8)
Fault reset           rising edge of bit 7        15 (Fault→SOD)
====================  ==========================  =====================================

Transition 0/1 (start → Not ready → Switch on disabled) are the drive's own at boot,
12 also follows a finished quick stop (605Ah 0..4), 13 any state → Fault reaction
active on a fault, 14 Fault reaction active → Fault once the fault reaction is done.
"""

from __future__ import annotations

from enum import Enum

from firmware_bridge.can.cia402 import frames as f

PS = f.PowerState
#: controlword bits
CW_SWITCH_ON, CW_ENABLE_VOLTAGE, CW_QUICK_STOP, CW_ENABLE_OPERATION = 0x01, 0x02, 0x04, 0x08
CW_FAULT_RESET, CW_HALT = 0x80, 0x100
#: statusword bits beside the state coding (bits 0-3, 5, 6)
SW_VOLTAGE_ENABLED, SW_REMOTE, SW_TARGET_REACHED = 0x0010, 0x0200, 0x0400
#: bit 12, operation mode specific: profile velocity "speed = 0", cyclic synchronous
#: velocity "target velocity used as the control loop's input"
SW_OMS_12 = 0x1000


class Command(Enum):
    """What a controlword asks for (CiA 402-2 command coding)."""

    NONE = "none"                       # bit 7 set: only its rising edge acts (a fault reset)
    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"             # also "disable operation" from Operation enabled
    ENABLE_OPERATION = "enable operation"   # also "switch on + enable operation"
    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"


def command(cw: int) -> Command:
    """The command a controlword codes (bits 7, 3..0; the others are mode specific)."""
    if cw & CW_FAULT_RESET:
        return Command.NONE
    if not cw & CW_ENABLE_VOLTAGE:
        return Command.DISABLE_VOLTAGE
    if not cw & CW_QUICK_STOP:
        return Command.QUICK_STOP
    if not cw & CW_SWITCH_ON:
        return Command.SHUTDOWN
    return Command.ENABLE_OPERATION if cw & CW_ENABLE_OPERATION else Command.SWITCH_ON


C = Command
#: (state, command) → (next state, the transitions taken); every pair not listed keeps
#: the state (Fault and Fault reaction active take no command but the fault reset)
TRANSITIONS: dict[tuple[f.PowerState, Command], tuple[f.PowerState, tuple[int, ...]]] = {
    (PS.SWITCH_ON_DISABLED, C.SHUTDOWN): (PS.READY_TO_SWITCH_ON, (2,)),
    (PS.READY_TO_SWITCH_ON, C.SWITCH_ON): (PS.SWITCHED_ON, (3,)),
    (PS.READY_TO_SWITCH_ON, C.ENABLE_OPERATION): (PS.OPERATION_ENABLED, (3, 4)),
    (PS.SWITCHED_ON, C.ENABLE_OPERATION): (PS.OPERATION_ENABLED, (4,)),
    (PS.OPERATION_ENABLED, C.SWITCH_ON): (PS.SWITCHED_ON, (5,)),
    (PS.SWITCHED_ON, C.SHUTDOWN): (PS.READY_TO_SWITCH_ON, (6,)),
    (PS.READY_TO_SWITCH_ON, C.DISABLE_VOLTAGE): (PS.SWITCH_ON_DISABLED, (7,)),
    (PS.READY_TO_SWITCH_ON, C.QUICK_STOP): (PS.SWITCH_ON_DISABLED, (7,)),
    (PS.OPERATION_ENABLED, C.SHUTDOWN): (PS.READY_TO_SWITCH_ON, (8,)),
    (PS.OPERATION_ENABLED, C.DISABLE_VOLTAGE): (PS.SWITCH_ON_DISABLED, (9,)),
    (PS.SWITCHED_ON, C.DISABLE_VOLTAGE): (PS.SWITCH_ON_DISABLED, (10,)),
    (PS.SWITCHED_ON, C.QUICK_STOP): (PS.SWITCH_ON_DISABLED, (10,)),
    (PS.OPERATION_ENABLED, C.QUICK_STOP): (PS.QUICK_STOP_ACTIVE, (11,)),
    (PS.QUICK_STOP_ACTIVE, C.DISABLE_VOLTAGE): (PS.SWITCH_ON_DISABLED, (12,)),
    (PS.QUICK_STOP_ACTIVE, C.ENABLE_OPERATION): (PS.OPERATION_ENABLED, (16,)),
}
_NONE: tuple[int, ...] = ()


def transition(state: f.PowerState, cw: int, *, quick_stop_option: int = 2,
               stay_disabled: bool = False) -> tuple[f.PowerState, tuple[int, ...]]:
    """The state after controlword ``cw`` in ``state`` and the transitions taken (none:
    the state kept). Fault and the fault reset's edge are the drive's own (it knows the
    previous controlword and whether the fault is gone).

    Args:
        quick_stop_option: 605Ah; transition 16 (Quick stop active → Operation
            enabled) exists only for 5..8 (the drive stays in Quick stop active).
        stay_disabled: the ``stay_disabled`` fault: Shutdown is ignored in Switch on
            disabled.
    """
    hit = TRANSITIONS.get((state, command(cw)))
    if hit is None:
        return state, _NONE
    nxt, taken = hit
    if taken == (16,) and not 5 <= quick_stop_option <= 8:
        return state, _NONE
    if taken == (2,) and stay_disabled:
        return state, _NONE
    return nxt, taken


#: the state coding bits (0-3, 5, 6) and voltage enabled (bit 4) of each state
STATE_BITS = {
    PS.NOT_READY_TO_SWITCH_ON: 0x0000, PS.SWITCH_ON_DISABLED: 0x0040,
    PS.READY_TO_SWITCH_ON: 0x0031, PS.SWITCHED_ON: 0x0033, PS.OPERATION_ENABLED: 0x0037,
    PS.QUICK_STOP_ACTIVE: 0x0017, PS.FAULT_REACTION_ACTIVE: 0x001F, PS.FAULT: 0x0008,
}


def statusword(state: f.PowerState, *, target_reached: bool, oms_12: bool) -> int:
    """The statusword 6041h: the state's coding, bit 9 remote (the controlword is
    processed: every state after Not ready to switch on), bit 10 target reached and
    the mode-specific bit 12 (see :data:`SW_OMS_12`)."""
    sw = STATE_BITS[state]
    if state is not PS.NOT_READY_TO_SWITCH_ON:
        sw |= SW_REMOTE
    if target_reached:
        sw |= SW_TARGET_REACHED
    if oms_12:
        sw |= SW_OMS_12
    return sw


__all__ = ["CW_FAULT_RESET", "CW_HALT", "STATE_BITS", "SW_OMS_12", "SW_REMOTE",
           "SW_TARGET_REACHED", "TRANSITIONS", "Command", "command", "statusword",
           "transition"]
