"""One simulated CiA 402 drive built on canopen's own ``LocalNode`` (:class:`SimulatedCia402Drive`).

The drive is a ``canopen.LocalNode`` loading the vehicle's EDS, on a
``canopen.Network`` of its own: canopen's SDO server answers the controller's
configuration, its NMT slave follows NMT commands and produces the heartbeat
(1017h), its RPDO/TPDO maps (read from what the controller wrote, at NMT start)
decode the commands and send the feedback, its EMCY producer sends
emergencies. canopen is used unmodified. Around it this module adds what a
drive does and canopen does not: the CiA 402 power state machine driven by the
controlword (:mod:`hil.sim.cia402.power`), first-order velocity dynamics, the RPDO
deadline as its command watchdog (RPDO1 event timer 1400h:05 → EMCY 8250h and
Fault), SYNC handling in cyclic synchronous velocity, and the faults of
:data:`FAULT_PARAMS` (:mod:`hil.sim.base` injects them).

Simulated time: the drive's network sends on a :class:`~hil.sim.cia402.sim_bus.SimTimeBus`;
each received frame is fed synchronously to ``Network.notify``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import can
import canopen
import numpy as np
from canopen.sdo.exceptions import SdoAbortedError
from pydantic import BaseModel, Field

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.od import resolve_eds
from firmware_bridge.can.frame import Frame
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.sim.base import SimBus, SimCounters, SimDriveABC
from hil.sim.cia402.power import FAULT_RESET, next_state
from hil.sim.cia402.sim_bus import SimTimeBus
from hil.sim.faults import COMMON_PARAMS, FaultKind, NoParams
from hil.sim.params import SimDriveParams

PS = f.PowerState
EMCY_RPDO_TIMEOUT = 0x8250   # CiA 301: "RPDO timeout"
EMCY_DEFAULT = 0x5000        # "Device hardware"


class ErrorParams(NoParams):
    """``error``: this EMCY code is sent, the drive enters Fault (velocity coasts)."""

    emcy_code: int = Field(EMCY_DEFAULT, gt=0, le=0xFFFF)


class AbortParams(NoParams):
    """``sdo_abort``: SDO writes to ``index`` are aborted with ``code``."""

    index: int = Field(0x6060, ge=0, le=0xFFFF)
    code: int = Field(0x06090030, gt=0, le=0xFFFFFFFF)   # value range exceeded


#: the fault kinds a CiA 402 drive takes: the common ones (no_feedback: no TPDOs),
#: error [emcy_code], heartbeat_stop, stay_disabled, sdo_abort [index, code]
FAULT_PARAMS: dict[FaultKind, type[NoParams]] = {
    **COMMON_PARAMS, FaultKind.ERROR: ErrorParams, FaultKind.HEARTBEAT_STOP: NoParams,
    FaultKind.STAY_DISABLED: NoParams, FaultKind.SDO_ABORT: AbortParams,
}


@dataclass(slots=True)
class Cia402SimCounters(SimCounters):
    """:class:`~hil.sim.base.SimCounters` (``rx_frames``: handed to canopen) plus EMCY."""

    emcy_sent: int = 0


def _maps(pdo: Any) -> list[Any]:
    """The PdoMap objects of a canopen RPDO/TPDO, in order."""
    maps = pdo.map
    assert maps is not None
    return list(maps.values())


class SimulatedCia402Drive(SimDriveABC):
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
        self._u_per_turn_s = 60.0 if d.velocity_unit == "rpm" else float(d.increments_per_rev or 0)
        #: position actual 6064h units per motor turn: increments, else 1/1000 turn
        self._pos_per_turn = float(d.increments_per_rev or 1000)
        self._vel_limit_u = (p.vel_limit_turns_s or vehicle.geometry.motor_rpm_max / 60.0
                             ) * self._u_per_turn_s
        self.sim_bus = SimTimeBus(self)
        self.network = canopen.Network(self.sim_bus)  # type: ignore[arg-type]
        self.od = canopen.import_od(str(resolve_eds(d.eds_path, None)), node_id)
        self.node = canopen.LocalNode(node_id, self.od)
        self.network.add_node(self.node)
        self.network.subscribe(0x000, self._on_nmt)          # after canopen's NMT slave
        self.network.subscribe(f.COB_SYNC, self._on_sync)
        self.node.add_write_callback(self._on_sdo_write)
        for m in _maps(self.node.rpdo):
            m.add_callback(self._on_rpdo)
        self._subscribed: list[tuple[int, Any]] = []
        self._rpdo_vars: dict[int, tuple[Any, Any]] = {}
        self._stay_disabled = False
        self._fault_emcy = 0
        self._abort: AbortParams | None = None
        self._tpdo_cobs: set[int] = set()
        # drive state
        self.state = PS.SWITCH_ON_DISABLED
        self.controlword = 0
        self.target_u = 0            # 60FFh, drive velocity units
        self.velocity_u = 0.0        # actual, drive velocity units
        self.vel_turns_s = 0.0       # actual, motor turns/s (velocity_u in turns/s)
        self.pos_turns = 0.0         # motor turns
        self.emcy_code = 0
        self._mode_code = 0
        self._rpdo_sync = False
        self._pending_rpdo: tuple[int, int] | None = None
        self._sync_tpdos: list[Any] = []
        self._sync_count = 0
        self._deadline_ns = 0
        self._fed_ns: int | None = None
        self._last_ns: int | None = None
        self._booted = False
        self._now_ns = 0

    # -- faults -----------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self.state is PS.OPERATION_ENABLED

    def status_text(self) -> str:
        return f"{self.state.label} nmt={self.node.nmt.state}"

    def _apply_protocol_faults(self, faults: Mapping[FaultKind, BaseModel]) -> None:
        self._stay_disabled = FaultKind.STAY_DISABLED in faults
        err, ab = faults.get(FaultKind.ERROR), faults.get(FaultKind.SDO_ABORT)
        self._fault_emcy = err.emcy_code if isinstance(err, ErrorParams) else 0
        self._abort = ab if isinstance(ab, AbortParams) else None

    def _on_fault_set(self, kind: FaultKind) -> None:
        if kind is FaultKind.ERROR:
            self._enter_fault(self._fault_emcy)
        if kind is FaultKind.HEARTBEAT_STOP:
            self.node.nmt.stop_heartbeat()

    def _on_fault_cleared(self, kind: FaultKind) -> None:
        """A latched Fault stays until a fault reset, as on a drive."""
        if kind is FaultKind.HEARTBEAT_STOP and self._booted:
            self.node.nmt.start_heartbeat(self._od_int(0x1017, 0))

    def _od_int(self, index: int, sub: int) -> int:
        """An unsigned value of the node's dictionary, as canopen's LocalNode holds it."""
        return int.from_bytes(self.node.get_data(index, sub), "little")

    # -- canopen callbacks ------------------------------------------------------------
    def _on_sdo_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        ab = self._abort
        if ab is not None and index == ab.index:
            raise SdoAbortedError(ab.code)
        if index == 0x6060:
            mode = int(od.decode_raw(data))
            if mode not in (3, 9):
                raise SdoAbortedError(0x06090030)  # value range of parameter exceeded
            self._mode_code = mode
        if index == 0x1017 and FaultKind.HEARTBEAT_STOP in self.faults:
            self.node.nmt.stop_heartbeat()  # canopen's NMT slave just restarted it

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != 2 or data[1] not in (0, self.node_id):
            return
        if self.node.nmt.state == "OPERATIONAL":
            self._start_pdos()
        else:
            self._stop_pdos()

    def _start_pdos(self) -> None:
        """At NMT start: canopen reads the maps the controller wrote (through its SDO
        server's data store) and starts event-timer TPDOs on the network."""
        self._stop_pdos()
        node = self.node
        node.rpdo.read()
        node.tpdo.read()
        self._rpdo_vars = {}
        self._subscribed = [(m.cob_id, m.on_message) for m in (
            *_maps(node.rpdo), *_maps(node.tpdo)) if m.enabled and m.cob_id is not None]
        rp = _maps(node.rpdo)[0]
        self._deadline_ns = self._od_int(0x1400, 5) * 1_000_000  # RPDO1 event timer, ms
        self._rpdo_sync = rp.trans_type is not None and rp.trans_type <= 240
        self._sync_tpdos = []
        self._sync_count = 0
        self._tpdo_cobs = set()
        for m in _maps(node.tpdo):
            if not m.enabled:
                continue
            self._tpdo_cobs.add(m.cob_id)
            if m.trans_type is not None and m.trans_type <= 240:
                self._sync_tpdos.append(m)
            elif m.event_timer:
                m.start(m.event_timer / 1000.0)
        self._fed_ns = self._now_ns
        self._publish()

    def _stop_pdos(self) -> None:
        for cob, cb in self._subscribed:
            self.network.unsubscribe(cob, cb)
        self._subscribed = []
        self.node.tpdo.stop()
        self._sync_tpdos = []

    def _on_rpdo(self, m: Any) -> None:
        vars_ = self._rpdo_vars.get(id(m))
        if vars_ is None:  # canopen's map variables for 6040h and 60FFh, found once per read
            vars_ = self._rpdo_vars[id(m)] = (m[0x6040], m[0x60FF])
        cw, target = int(vars_[0].raw), int(vars_[1].raw)
        self._fed_ns = self._now_ns
        if self._rpdo_sync:
            self._pending_rpdo = (cw, target)
        else:
            self._apply_command(cw, target)

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.node.nmt.state != "OPERATIONAL":
            return
        if self._pending_rpdo is not None:
            self._apply_command(*self._pending_rpdo)
            self._pending_rpdo = None
        self._sync_count += 1
        due = [m for m in self._sync_tpdos if self._sync_count % m.trans_type == 0]
        if due:
            self._publish()
            for m in due:
                m.transmit()

    # -- the power state machine -------------------------------------------------------
    def _apply_command(self, cw: int, target: int) -> None:
        rising_reset = cw & FAULT_RESET and not self.controlword & FAULT_RESET
        self.controlword = cw
        lim = self._vel_limit_u
        self.target_u = int(max(-lim, min(lim, target)))
        if self.state is PS.FAULT:
            if rising_reset and not self._fault_emcy:
                self.state = PS.SWITCH_ON_DISABLED
                self.emcy_code = 0
                self._emcy(0)  # error reset
            return
        self.state = next_state(self.state, cw, stay_disabled=self._stay_disabled)

    def _enter_fault(self, code: int) -> None:
        if self.state is PS.FAULT:
            return
        self.state = PS.FAULT
        self.emcy_code = code
        self._emcy(code)
        self._publish()

    def _emcy(self, code: int) -> None:
        if not self._booted:
            return
        self.counters.emcy_sent += 1
        self.node.emcy.send(code, 0x01 if code else 0x00)

    def _publish(self) -> None:
        """The drive's values into its TPDO maps (canopen packs them)."""
        if not self._tpdo_cobs:
            return
        values = {0x6041: f.STATUSWORD[self.state], 0x606C: round(self.velocity_u),
                  0x6064: round(self.pos_turns * self._pos_per_turn) & 0xFFFFFFFF,
                  0x6061: self._mode_code}
        for m in _maps(self.node.tpdo):
            if not m.enabled:
                continue
            for var in m.map:
                v = values.get(var.index)
                if v is not None:
                    if var.index == 0x6064 and v >= 2**31:
                        v -= 2**32
                    var.raw = v

    # -- periodic ---------------------------------------------------------------------
    def handle(self, msg: can.Message, now_ns: int) -> None:
        """One received frame at ``now_ns``: through the faults, into canopen."""
        self._now_ns = now_ns
        if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            return
        if msg.arbitration_id not in self.network.subscribers:
            return   # nothing in this drive listens (another node's PDO, the controller's
            #          status frame): it is not this drive's traffic and takes no loss draw
        if not self._rx_fast and self._rx_dropped():
            return
        self.counters.rx_frames += 1
        try:
            self.network.notify(msg.arbitration_id, msg.data, msg.timestamp)
        except Exception:  # noqa: BLE001 - a garbage frame must not stop the drive
            self.counters.rx_dropped += 1

    def step(self, now_ns: int) -> None:
        """Advance state, watchdog and dynamics to ``now_ns``; fire cyclic frames."""
        self._now_ns = now_ns
        if not self._booted:
            self._booted = True
            self.node.nmt.state = "RESET"          # boot-up message
            self.node.nmt.state = "PRE-OPERATIONAL"  # starts the heartbeat per 1017h
        last = self._last_ns
        dt = 0.0 if last is None else (now_ns - last) * 1e-9
        self._last_ns = now_ns
        if self._fault_emcy and self.state is not PS.FAULT:
            self._enter_fault(self._fault_emcy)
        if (self.state is PS.OPERATION_ENABLED and self._deadline_ns and self._fed_ns is not None
                and now_ns - self._fed_ns > self._deadline_ns and self._subscribed):
            # the RPDO deadline is monitored while the PDOs run (NMT operational)
            self._enter_fault(EMCY_RPDO_TIMEOUT)
        if dt > 0:
            self._integrate(dt)
        if self.sim_bus.due(now_ns):
            self._publish()  # the values canopen's TPDO maps send now
            self.sim_bus.fire(now_ns)

    def _integrate(self, dt: float) -> None:
        p, u = self.params, self._u_per_turn_s
        v = self.velocity_u
        if self.state is PS.OPERATION_ENABLED:
            dv = (self.target_u - v) * -math.expm1(-dt / p.time_constant_s)
        elif self.state is PS.QUICK_STOP_ACTIVE:
            dv = -v * -math.expm1(-dt / p.time_constant_s)
        else:
            dv = -v * -math.expm1(-dt / p.coast_time_constant_s)
        m = p.accel_limit_turns_s2 * u * dt
        v += max(-m, min(m, dv))
        self.velocity_u = v
        self.vel_turns_s = vt = v / u
        self.pos_turns += vt * dt
        if self.state is PS.QUICK_STOP_ACTIVE and abs(v) < 1e-3 * u:
            self.state = PS.SWITCH_ON_DISABLED   # quick stop option code 2

    # -- send ---------------------------------------------------------------------------
    def transmit(self, msg: can.Message) -> None:
        """Every frame canopen sends, through the fault injection (no_feedback drops
        the TPDOs, after the drop fault's draw), stamped with the drive's time."""
        if not self._tx_fast and self._tx_dropped():
            return
        if self._no_feedback and msg.arbitration_id in self._tpdo_cobs:
            self.counters.tx_dropped += 1
            return
        self._send_out(Frame(arbitration_id=msg.arbitration_id, is_extended_id=False,
                             data=bytes(msg.data), timestamp=self._now_ns * 1e-9))


__all__ = ["EMCY_DEFAULT", "EMCY_RPDO_TIMEOUT", "FAULT_PARAMS", "AbortParams",
           "Cia402SimCounters", "ErrorParams", "SimulatedCia402Drive"]
