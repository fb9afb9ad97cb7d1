"""The simulated CiA 402 drive's power state machine, table by table: CiA 402-2's
command coding and transitions 2-12 and 16 restated here (a second specification),
every state × command, with the quick stop option codes that gate transition 16."""

from __future__ import annotations

import pytest

from firmware_bridge.can.cia402.frames import PowerState as PS
from firmware_bridge.can.cia402.frames import power_state
from hil.sim.cia402.power import statusword, transition

# controlword commands, bits 7, 3..0 (CiA 402-2 "command coding")
SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP = 0x06, 0x07, 0x0F, 0x00, 0x02
QUICK_STOP_ALT, DISABLE_VOLTAGE_ALT = 0x0B, 0x05      # same commands, don't-care bits set
FAULT_RESET = 0x80
COMMANDS = (SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, QUICK_STOP_ALT,
            DISABLE_VOLTAGE_ALT)
STATES = tuple(PS)
#: (state, command) → (next state, transitions); any pair not listed keeps its state
TABLE = {
    (PS.SWITCH_ON_DISABLED, SHUTDOWN): (PS.READY_TO_SWITCH_ON, (2,)),
    (PS.READY_TO_SWITCH_ON, SWITCH_ON): (PS.SWITCHED_ON, (3,)),
    (PS.READY_TO_SWITCH_ON, ENABLE): (PS.OPERATION_ENABLED, (3, 4)),   # switch on + enable
    (PS.SWITCHED_ON, ENABLE): (PS.OPERATION_ENABLED, (4,)),
    (PS.OPERATION_ENABLED, SWITCH_ON): (PS.SWITCHED_ON, (5,)),          # disable operation
    (PS.SWITCHED_ON, SHUTDOWN): (PS.READY_TO_SWITCH_ON, (6,)),
    (PS.OPERATION_ENABLED, SHUTDOWN): (PS.READY_TO_SWITCH_ON, (8,)),
    (PS.OPERATION_ENABLED, QUICK_STOP): (PS.QUICK_STOP_ACTIVE, (11,)),
    (PS.OPERATION_ENABLED, QUICK_STOP_ALT): (PS.QUICK_STOP_ACTIVE, (11,)),
    **{(PS.READY_TO_SWITCH_ON, c): (PS.SWITCH_ON_DISABLED, (7,))
       for c in (DISABLE_VOLTAGE, DISABLE_VOLTAGE_ALT, QUICK_STOP, QUICK_STOP_ALT)},
    **{(PS.OPERATION_ENABLED, c): (PS.SWITCH_ON_DISABLED, (9,))
       for c in (DISABLE_VOLTAGE, DISABLE_VOLTAGE_ALT)},
    **{(PS.SWITCHED_ON, c): (PS.SWITCH_ON_DISABLED, (10,))
       for c in (DISABLE_VOLTAGE, DISABLE_VOLTAGE_ALT, QUICK_STOP, QUICK_STOP_ALT)},
    **{(PS.QUICK_STOP_ACTIVE, c): (PS.SWITCH_ON_DISABLED, (12,))
       for c in (DISABLE_VOLTAGE, DISABLE_VOLTAGE_ALT)},
}


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("cw", COMMANDS)
def test_every_state_and_command(state: PS, cw: int) -> None:
    assert transition(state, cw) == TABLE.get((state, cw), (state, ()))
    assert transition(state, cw | FAULT_RESET) == (state, ())   # bit 7: only its edge acts


@pytest.mark.parametrize("option", range(9))
def test_transition_16_only_with_quick_stop_option_5_to_8(option: int) -> None:
    want = (PS.OPERATION_ENABLED, (16,)) if 5 <= option <= 8 else (PS.QUICK_STOP_ACTIVE, ())
    assert transition(PS.QUICK_STOP_ACTIVE, ENABLE, quick_stop_option=option) == want


def test_stay_disabled_ignores_only_shutdown_from_switch_on_disabled() -> None:
    assert transition(PS.SWITCH_ON_DISABLED, SHUTDOWN, stay_disabled=True) == (
        PS.SWITCH_ON_DISABLED, ())
    assert transition(PS.SWITCHED_ON, SHUTDOWN, stay_disabled=True)[0] is PS.READY_TO_SWITCH_ON


@pytest.mark.parametrize("state", STATES)
def test_statusword_codes_the_state_and_the_extra_bits(state: PS) -> None:
    sw = statusword(state, target_reached=True, oms_12=True)
    assert power_state(sw) is state          # the master's decoding of the state coding
    remote = state is not PS.NOT_READY_TO_SWITCH_ON
    assert bool(sw & 0x0200) is remote and sw & 0x0400 and sw & 0x1000
    assert statusword(state, target_reached=False, oms_12=False) & 0x1400 == 0
