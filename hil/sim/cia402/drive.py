"""One simulated CiA 402 drive built on canopen's own ``LocalNode`` (:class:`SimulatedCia402Drive`).

The drive is a ``canopen.LocalNode`` loading the vehicle's EDS, on a
``canopen.Network`` of its own. canopen, unmodified, provides the object dictionary,
the SDO server, the heartbeat producer (1017h), the boot-up message and the EMCY
producer. Around it the drive is what CiA 301 and CiA 402 say a drive is (see
docs/cia402.md, "The simulator", for every clause and its source):

- one value per object: SDO reads of 6040h, 6041h, 6060h, 6061h, 6064h, 606Ch,
  60FFh, 603Fh and 1001h return what the drive does now, SDO writes to 6040h, 60FFh
  and 6060h act as the RPDO's do; writes are refused with CiA 301's abort codes
  (access, value range, PDO mapping: :mod:`.pdo`);
- NMT (:meth:`_on_nmt`): start, stop, enter pre-operational, reset node (every
  object back to its default, the application restarted) and reset communication
  (1000h-1FFFh back to defaults), each reset followed by the boot-up message and
  Pre-operational; PDOs only in Operational, SDO not in Stopped, EMCY not in
  Stopped; leaving Operational (and any reset) aborts the connection as 6007h says;
- PDOs (:mod:`.pdo`): read from the dictionary at NMT start, RPDO deadline
  monitoring (1400h:05) in Operational whatever the power state, EMCY 8250h and
  1029h's communication error behaviour; TPDOs on SYNC, on their event timer and,
  event-driven (254/255), on a change of the statusword or the mode display;
- the power state machine and motor (:mod:`.stage`), errors and 1001h (:mod:`.errors`).

Simulated time: the drive's network sends on a :class:`~hil.sim.cia402.sim_bus.SimTimeBus`;
each received frame is fed synchronously to ``Network.notify`` (the valid RPDOs are
decoded by the drive itself, with one ``struct`` each).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import can
import canopen
import numpy as np
from canopen.sdo.exceptions import SdoAbortedError
from pydantic import BaseModel

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.od import resolve_eds
from firmware_bridge.can.frame import Frame
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.sim.base import SimBus, SimDriveABC
from hil.sim.cia402 import pdo
from hil.sim.cia402.errors import EMCY_RPDO_TIMEOUT, ActiveErrors
from hil.sim.cia402.faults import (
    EMCY_DEFAULT,
    FAULT_PARAMS,
    AbortParams,
    Cia402SimCounters,
    ErrorParams,
    ModeParams,
    NmtResetParams,
)
from hil.sim.cia402.nmt import INITIALISING, OPERATIONAL, PRE_OPERATIONAL, NmtMixin
from hil.sim.cia402.pdo_run import PdoRunMixin
from hil.sim.cia402.power import CW_FAULT_RESET
from hil.sim.cia402.sim_bus import SimTimeBus
from hil.sim.cia402.stage import OPTION_OBJECTS, PowerStage
from hil.sim.faults import FaultKind
from hil.sim.params import SimDriveParams

PS = f.PowerState
_I32 = 2**31


def _i32(v: float) -> int:
    return (round(v) + _I32) % (2 * _I32) - _I32


class SimulatedCia402Drive(PdoRunMixin, NmtMixin, SimDriveABC):
    """One CiA 402 velocity drive: a canopen ``LocalNode`` plus its drive behaviour.

    Args:
        bus: the python-can bus frames are sent on (a pair reads it and calls
            :meth:`handle` per frame; alone, :meth:`tick` does).
        node_id: 1..127.
        vehicle: a ``drive.protocol: cia402`` vehicle (EDS, velocity unit, gear).
        rng: the only randomness (drop/corrupt faults).
        params: dynamics (:class:`~hil.sim.params.SimDriveParams`; velocities are
            converted from motor turns/s to the drive's velocity unit).

    Raises:
        ConfigError: not a CiA 402 vehicle, or node id out of range.
    """

    FAULT_PARAMS = FAULT_PARAMS
    counters: Cia402SimCounters

    def __init__(self, bus: SimBus, node_id: int, vehicle: VehicleConfig, *,
                 rng: np.random.Generator, params: SimDriveParams | None = None) -> None:
        d = vehicle.drive
        if not isinstance(d, Cia402DriveConfig):
            raise ConfigError("cia402_sim", "drive.protocol", "cia402 vehicle needed")
        if not 1 <= node_id <= 127:
            raise ConfigError("cia402_sim", "node_id", f"1..127, got {node_id}")
        super().__init__(bus, node_id, rng=rng, params=params, counters=Cia402SimCounters())
        p = self.params
        #: drive velocity units per motor turn/s
        u = 60.0 if d.velocity_unit == "rpm" else float(d.increments_per_rev or 0)
        #: position actual 6064h units per motor turn: increments, else 1/1000 turn
        self._pos_per_turn = float(d.increments_per_rev or 1000)
        self._u_per_turn_s = u
        self.power = PowerStage(p, u, (p.vel_limit_turns_s or vehicle.geometry.motor_rpm_max
                                       / 60.0) * u)
        self.errors = ActiveErrors()
        self.sim_bus = SimTimeBus(self)
        self.network = canopen.Network(self.sim_bus)  # type: ignore[arg-type]
        self.od = canopen.import_od(str(resolve_eds(d.eds_path, None)), node_id)
        self.node = canopen.LocalNode(node_id, self.od)
        self.network.add_node(self.node)
        self.network.unsubscribe(0x000, self.node.nmt.on_command)   # NMT is the drive's
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(f.COB_SYNC, self._on_sync)
        self.node.add_read_callback(self._on_sdo_read)
        self.node.add_write_callback(self._on_sdo_write)
        self._sdo_rx = f.COB_SDO_RX + node_id
        st = self.power
        #: the objects whose value is the drive's own (SDO and TPDO view)
        self._readers: dict[int, Callable[[], Any]] = {
            0x6040: lambda: st.controlword, 0x6041: self._statusword,
            0x6060: lambda: self._mode_req, 0x6061: lambda: st.mode,
            0x6064: lambda: _i32(self.pos_turns * self._pos_per_turn),
            0x606C: lambda: _i32(st.velocity_u), 0x60FF: lambda: st.target_cmd,
            0x603F: lambda: self.errors.last_code, 0x1001: lambda: self.errors.register}
        #: the objects an SDO write or an RPDO makes the drive act on
        self._writers: dict[int, Callable[[Any], None]] = {
            0x6040: self._set_controlword, 0x60FF: st.set_target, 0x6060: self._set_mode}
        self._stay_disabled = self._rpdo_loss = False
        self._fault_emcy = 0
        self._abort: AbortParams | None = None
        self._wrong_mode: int | None = None
        self._mode_req = 0
        self.pos_turns = 0.0
        self.vel_turns_s = 0.0
        self._last_ns: int | None = None
        self._now_ns = 0
        self._sw = 0
        self._init_nmt()
        self._load_options()

    # -- state ------------------------------------------------------------------------
    @property
    def state(self) -> f.PowerState:
        """The power state."""
        return self.power.state

    @property
    def emcy_code(self) -> int:
        """603Fh: the last error's EMCY code (0: none)."""
        return self.errors.last_code

    @property
    def running(self) -> bool:
        return self.power.state is PS.OPERATION_ENABLED

    def status_text(self) -> str:
        return f"{self.power.state.label} nmt={self.node.nmt.state}"

    def _u8(self, index: int, sub: int, default: int) -> int:
        try:
            return int.from_bytes(self.node.get_data(index, sub), "little")
        except (SdoAbortedError, KeyError):
            return default

    def _value(self, index: int) -> int:
        """A sub-index 0 object's value now (default or written; not a live object)."""
        return int(pdo.od_variable(self.node, index, 0).decode_raw(self.node.get_data(index, 0)))

    def _load_options(self) -> None:
        """The option codes and windows from the dictionary (defaults or written), and
        the mode of operation 6060h as stored (its default at boot and after a reset
        node, which empties the application area; kept by a reset communication)."""
        o = self.power.options
        for index, name in OPTION_OBJECTS.items():
            if index in self.od:
                setattr(o, name, self._value(index))
        self._mode_req = 0
        if 0x6060 in self.od:
            var = pdo.od_variable(self.node, 0x6060, 0)
            stored = self.node.data_store.get(0x6060, {}).get(0)
            self._mode_req = int(var.decode_raw(stored) if stored is not None else
                                 (var.value if var.value is not None else var.default) or 0)
        self.power.mode = self._wrong_mode if self._wrong_mode is not None else self._mode_req

    def _statusword(self) -> int:
        return self.power.statusword(self._now_ns)

    # -- faults -----------------------------------------------------------------------
    def _apply_protocol_faults(self, faults: Mapping[FaultKind, BaseModel]) -> None:
        self._stay_disabled = FaultKind.STAY_DISABLED in faults
        self._rpdo_loss = FaultKind.RPDO_LOSS in faults
        err, ab, wm = (faults.get(FaultKind.ERROR), faults.get(FaultKind.SDO_ABORT),
                       faults.get(FaultKind.WRONG_MODE))
        self._fault_emcy = err.emcy_code if isinstance(err, ErrorParams) else 0
        self._abort = ab if isinstance(ab, AbortParams) else None
        self._wrong_mode = wm.mode if isinstance(wm, ModeParams) else None

    def _on_fault_set(self, kind: FaultKind) -> None:
        if kind is FaultKind.ERROR:
            self._fault(self._fault_emcy)
        elif kind is FaultKind.HEARTBEAT_STOP:
            self.node.nmt.stop_heartbeat()
        elif kind is FaultKind.WRONG_MODE and self._wrong_mode is not None:
            self.power.mode = self._wrong_mode
        elif kind is FaultKind.NMT_RESET:
            p = self.faults[kind]
            assert isinstance(p, NmtResetParams)
            msg = f.nmt_frame(p.command_code, self.node_id)   # from a third node on the bus
            msg.timestamp = self._now_ns * 1e-9
            try:
                self._bus.send(msg)
            except can.CanError:
                self.counters.tx_errors += 1
            self._on_nmt(0x000, msg.data, msg.timestamp)

    def _on_fault_cleared(self, kind: FaultKind) -> None:
        """A latched Fault stays until a fault reset, as on a drive."""
        if kind is FaultKind.HEARTBEAT_STOP and self._nmt != INITIALISING:
            self.node.nmt.start_heartbeat(self._u8(0x1017, 0, 0))

    def _fault(self, code: int) -> None:
        """An error that faults the power stage (transition 13), with its EMCY."""
        if self.errors.raise_(code, fault=True):
            self._emcy(code)
        self.power.fault()

    def _emcy(self, code: int) -> None:
        """The EMCY of ``code`` (0: error reset) with 1001h, where NMT allows an EMCY."""
        if self._nmt in (PRE_OPERATIONAL, OPERATIONAL):
            self.counters.emcy_sent += 1
            self.node.emcy.send(code, self.errors.register)

    # -- the drive's objects ----------------------------------------------------------
    def _set_controlword(self, cw: int) -> None:
        st = self.power
        if st.state is PS.FAULT or st.state is PS.FAULT_REACTION_ACTIVE:
            rising = cw & CW_FAULT_RESET and not st.controlword & CW_FAULT_RESET
            st.controlword = cw
            if rising and st.state is PS.FAULT and not self._fault_emcy:
                if self.errors.clear_faults():
                    self._emcy(0)
                st.state = PS.SWITCH_ON_DISABLED            # 15
            return
        st.command(cw, stay_disabled=self._stay_disabled)

    def _set_mode(self, mode: int) -> None:
        self._mode_req = mode
        if self._wrong_mode is None:
            self.power.mode = mode

    def _on_sdo_read(self, index: int, subindex: int, od: Any) -> Any:
        g = self._readers.get(index)
        return None if g is None or subindex else g()

    def _on_sdo_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        ab = self._abort
        if ab is not None and index == ab.index:
            raise SdoAbortedError(ab.code)
        value = od.decode_raw(data)
        if od.min is not None and value < od.min:
            raise SdoAbortedError(0x06090032)               # value written too low
        if od.max is not None and value > od.max:
            raise SdoAbortedError(0x06090031)               # value written too high
        allowed = self._allowed(index, subindex)
        if allowed is not None and value not in allowed:
            raise SdoAbortedError(pdo.ABORT_VALUE_RANGE)
        if pdo.check_write(self.node, index, subindex, value):
            self._pdo_dirty = True
            return
        w = self._writers.get(index)
        if w is not None and not subindex:
            w(value)
        name = OPTION_OBJECTS.get(index)
        if name is not None:
            setattr(self.power.options, name, int(value))
        if index == 0x1017 and FaultKind.HEARTBEAT_STOP in self.faults:
            self.node.nmt.stop_heartbeat()  # canopen's NMT slave just restarted it

    def _allowed(self, index: int, sub: int) -> range | set[int] | None:
        """The values an enumerated object takes (None: any)."""
        if index == 0x6060:
            modes = self._u8(0x6502, 0, 0)
            return {0} | {m for m in range(1, 11) if modes >> (m - 1) & 1}
        return {0x605A: range(9), 0x605B: range(2), 0x605C: range(2),
                0x605E: range(5), 0x6007: range(4)}.get(index) if not sub else (
            range(3) if index == 0x1029 and sub == 1 else None)

    def _rpdo_timeout(self) -> None:
        """An RPDO deadline passed: EMCY 8250h, the drive faults, and NMT as 1029h:01
        says (0 pre-operational, 1 no change, 2 stopped)."""
        self._fault(EMCY_RPDO_TIMEOUT)
        self._communication_error(self._u8(0x1029, 1, 1))

    # -- periodic ---------------------------------------------------------------------
    def handle(self, msg: can.Message, now_ns: int) -> None:
        """One received frame at ``now_ns``: through the faults, into the drive."""
        self._now_ns = now_ns
        if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            return
        aid = msg.arbitration_id
        if aid not in self._rx and aid not in self.network.subscribers:
            return   # nothing in this drive listens (another node's PDO, the controller's
            #          status frame): it is not this drive's traffic and takes no loss draw
        if not self._rx_fast and self._rx_dropped():
            return
        self.counters.rx_frames += 1
        rp = self._rx.get(aid)
        if rp is not None:
            if self._rpdo_loss:
                self.counters.rx_dropped += 1
            else:
                self._on_rpdo(rp, msg.data)
            return
        if aid == self._sdo_rx and not self._sdo_served:
            return                              # no SDO in Stopped
        try:
            self.network.notify(aid, msg.data, msg.timestamp)
        except Exception:  # noqa: BLE001 - a garbage frame must not stop the drive
            self.counters.rx_dropped += 1
        if self._pdo_dirty:
            self._pdo_dirty = False
            if self._nmt == OPERATIONAL:
                self._setup_pdos()

    def step(self, now_ns: int) -> None:
        """Advance state, watchdog and dynamics to ``now_ns``; fire cyclic frames."""
        self._now_ns = now_ns
        if self._nmt == INITIALISING:
            self._boot()
        last = self._last_ns
        self._last_ns = now_ns
        if self._fault_emcy and self._fault_emcy not in self.errors.codes:
            self._fault(self._fault_emcy)
        if self._nmt == OPERATIONAL:
            for rp in self._deadlines:
                t = rp.last_rx_ns
                if t is not None and not rp.timed_out and now_ns - t > rp.deadline_ns:
                    rp.timed_out = True
                    self._rpdo_timeout()
        st = self.power
        if last is not None and now_ns > last:
            dt = (now_ns - last) * 1e-9
            st.integrate(dt)
            self.vel_turns_s = vt = st.velocity_u / self._u_per_turn_s
            self.pos_turns += vt * dt
        st.update_windows(now_ns)
        if self._nmt == OPERATIONAL:
            self._event_pdos(now_ns)
        if self.sim_bus.due(now_ns):
            self.sim_bus.fire(now_ns)

    # -- send ---------------------------------------------------------------------------
    def transmit(self, msg: can.Message) -> None:
        """Every frame canopen sends (SDO, heartbeat, boot-up, EMCY), through the fault
        injection, stamped with the drive's time."""
        if not self._tx_fast and self._tx_dropped():
            return
        self._send_out(Frame(arbitration_id=msg.arbitration_id, is_extended_id=False,
                             data=bytes(msg.data), timestamp=self._now_ns * 1e-9))


__all__ = ["EMCY_DEFAULT", "EMCY_RPDO_TIMEOUT", "FAULT_PARAMS", "Cia402SimCounters",
           "SimulatedCia402Drive"]
