"""The simulated CiA 402 drive's NMT slave per CiA 301 (mixed into
:class:`~hil.sim.cia402.drive.SimulatedCia402Drive`).

States and commands (CiA 301 §7.2.8.3.1; heartbeat codes 00h boot-up, 04h Stopped,
05h Operational, 7Fh Pre-operational): 01h start (→ Operational), 02h stop
(→ Stopped), 80h enter pre-operational, 81h reset node, 82h reset communication,
to the node's id or 0 (all nodes). What each state serves: PDOs only in Operational;
SDO and EMCY in Pre-operational and Operational; NMT and the heartbeat in all three.

Reset communication sets the communication profile area (1000h-1FFFh) back to its
defaults; reset node also the application (2000h-9FFFh, and the drive itself: power
stage off in Switch on disabled, the motor coasting, errors cleared). Both end with
the boot-up message and Pre-operational, the heartbeat restarted from 1017h's default.

Leaving Operational (for Pre-operational or Stopped), entering Stopped and a reset
abort the drive's connection: it acts as 6007h (abort connection option code) says:
0 nothing, 1 a fault (EMCY 8100h), 2 disable voltage, 3 quick stop. CiA 402 lists NMT
Stopped and the resets among 6007h's events; the simulator adds Operational →
Pre-operational, after which its RPDOs stop as well (else a drive in Operation
enabled would hold its last target for ever). A communication error (the RPDO
deadline) changes the NMT state as 1029h:01 says (0 Pre-operational if Operational,
1 no change, 2 Stopped).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hil.sim.cia402.errors import EMCY_COMMUNICATION
from hil.sim.cia402.power import Command
from hil.sim.faults import FaultKind

if TYPE_CHECKING:
    from hil.sim.cia402 import pdo
    from hil.sim.cia402.errors import ActiveErrors
    from hil.sim.cia402.stage import PowerStage

INITIALISING, STOPPED, OPERATIONAL, PRE_OPERATIONAL = 0x00, 0x04, 0x05, 0x7F
#: canopen's NMT state names (its ``NmtSlave.state`` setter)
_NAMES = {STOPPED: "STOPPED", OPERATIONAL: "OPERATIONAL", PRE_OPERATIONAL: "PRE-OPERATIONAL"}
_START, _STOP, _PRE_OP, _RESET_NODE, _RESET_COMM = 0x01, 0x02, 0x80, 0x81, 0x82
_COMM_AREA = range(0x1000, 0x2000)
_APP_AREA = range(0x2000, 0xA000)


class NmtMixin:
    """NMT state, boot-up and resets, and what each state serves."""

    node: Any
    power: PowerStage
    errors: ActiveErrors
    faults: dict[FaultKind, Any]
    node_id: int
    _rpdos: list[pdo.Rpdo]
    _tpdos: list[pdo.Tpdo]

    if TYPE_CHECKING:  # provided by the drive
        def _setup_pdos(self) -> None: ...

        def _load_options(self) -> None: ...

        def _fault(self, code: int) -> None: ...

    def _init_nmt(self) -> None:
        self._nmt = INITIALISING
        self._sdo_served = False
        self._pdo_dirty = False
        self._clear_pdos()

    def _clear_pdos(self) -> None:
        self._rpdos, self._tpdos = [], []
        self._rx: dict[int, pdo.Rpdo] = {}
        self._deadlines: list[pdo.Rpdo] = []
        self._event_tpdos: list[pdo.Tpdo] = []
        self._sync_tpdos: list[pdo.Tpdo] = []
        self._sw_tpdos: list[pdo.Tpdo] = []
        self._tpdo_cobs: set[int] = set()
        self._sync_count = 0

    def _boot(self) -> None:
        """Initialisation → boot-up message → Pre-operational (heartbeat per 1017h)."""
        self.node.nmt.state = "RESET"               # canopen sends the boot-up message
        self.node.nmt.state = "PRE-OPERATIONAL"     # and starts the heartbeat
        self._set_nmt(PRE_OPERATIONAL)

    def _set_nmt(self, state: int) -> None:
        self._nmt = state
        self._sdo_served = state in (PRE_OPERATIONAL, OPERATIONAL)
        if FaultKind.HEARTBEAT_STOP in self.faults:
            self.node.nmt.stop_heartbeat()

    def _on_nmt(self, can_id: int, data: bytes | bytearray, timestamp: float) -> None:
        if len(data) != 2 or data[1] not in (0, self.node_id) or self._nmt == INITIALISING:
            return
        cmd = data[0]
        if cmd == _START:
            self._go(OPERATIONAL)
        elif cmd == _STOP:
            self._go(STOPPED)
        elif cmd == _PRE_OP:
            self._go(PRE_OPERATIONAL)
        elif cmd in (_RESET_NODE, _RESET_COMM):
            self._reset(application=cmd == _RESET_NODE)

    def _go(self, state: int) -> None:
        old = self._nmt
        if state == old:
            return
        if old == OPERATIONAL:
            self._clear_pdos()
        if old == OPERATIONAL or state == STOPPED:
            self._abort_connection()
        self.node.nmt.state = _NAMES[state]
        self._set_nmt(state)
        if state == OPERATIONAL:
            self._setup_pdos()

    def _reset(self, *, application: bool) -> None:
        self._clear_pdos()
        if application:
            for index in [i for i in self.node.data_store if i in _APP_AREA]:
                del self.node.data_store[index]
            self.power.reset()
            self.errors.reset()
        else:
            self._abort_connection()
        for index in [i for i in self.node.data_store if i in _COMM_AREA]:
            del self.node.data_store[index]
        self._load_options()
        self._nmt = INITIALISING
        self._boot()

    def _abort_connection(self) -> None:
        """6007h's action (0 none, 1 fault, 2 disable voltage, 3 quick stop)."""
        action = self.power.options.abort_connection
        if action == 1:
            self._fault(EMCY_COMMUNICATION)
        elif action == 2:
            self.power.local_command(Command.DISABLE_VOLTAGE)
        elif action == 3:
            self.power.local_command(Command.QUICK_STOP)

    def _communication_error(self, behaviour: int) -> None:
        """1029h:01: 0 Pre-operational (only from Operational), 1 no change, 2 Stopped."""
        if behaviour == 0 and self._nmt == OPERATIONAL:
            self._go(PRE_OPERATIONAL)
        elif behaviour == 2:
            self._go(STOPPED)


__all__ = ["INITIALISING", "OPERATIONAL", "PRE_OPERATIONAL", "STOPPED", "NmtMixin"]
