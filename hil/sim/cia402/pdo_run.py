"""The PDOs a simulated CiA 402 drive runs in NMT Operational (mixed into
:class:`~hil.sim.cia402.drive.SimulatedCia402Drive`; the configuration and its checks
are :mod:`.pdo`'s).

RPDOs: decoded with one ``struct`` each and written to the drive's objects (the
controlword last, after the target it goes with); a synchronous one (transmission
type 0..240) waits for the next SYNC; shorter than its mapping it is not processed
(EMCY 8210h, CiA 301). TPDOs: 1..240 on every n-th SYNC, 0 on the SYNC after an
event, 254/255 (event-driven) on an event after the inhibit time 1800h:03 and on
the event timer 1800h:05 (restarted at each transmission, as CANopenNode does). The
event of a CiA 402 drive's TPDO is a change of the statusword 6041h or of the modes
of operation display 6061h it maps (and entering Operational); the measured values
(velocity, position) go with it and with the timer. Values are read when the PDO
is sent (the same readers as the SDO server's).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from canopen.sdo.exceptions import SdoAbortedError

from firmware_bridge.can.frame import Frame
from hil.sim.cia402 import pdo
from hil.sim.cia402.errors import EMCY_PDO_LENGTH
from hil.sim.cia402.nmt import OPERATIONAL

if TYPE_CHECKING:
    from hil.sim.cia402.errors import ActiveErrors
    from hil.sim.cia402.faults import Cia402SimCounters
    from hil.sim.cia402.stage import PowerStage


class PdoRunMixin:
    """The drive's valid PDOs and what it does with them."""

    node: Any
    power: PowerStage
    errors: ActiveErrors
    counters: Cia402SimCounters
    _now_ns: int
    _nmt: int
    _no_feedback: bool
    _tx_fast: bool
    _readers: dict[int, Callable[[], Any]]
    _writers: dict[int, Callable[[Any], None]]
    _rpdos: list[pdo.Rpdo]
    _tpdos: list[pdo.Tpdo]
    _rx: dict[int, pdo.Rpdo]
    _deadlines: list[pdo.Rpdo]
    _event_tpdos: list[pdo.Tpdo]
    _sync_tpdos: list[pdo.Tpdo]
    _sw_tpdos: list[pdo.Tpdo]
    _tpdo_cobs: set[int]
    _sync_count: int
    _sw: int

    if TYPE_CHECKING:  # provided by the drive and its base
        def _emcy(self, code: int) -> None: ...

        def _tx_dropped(self) -> bool: ...

        def _send_out(self, msg: Any) -> None: ...

    def _reader(self, index: int, sub: int) -> Callable[[], Any]:
        g = None if sub else self._readers.get(index)
        if g is not None:
            return g
        var = pdo.od_variable(self.node, index, sub)
        return lambda: var.decode_raw(self.node.get_data(index, sub))

    def _writer(self, index: int, sub: int) -> Callable[[Any], None]:
        w = None if sub else self._writers.get(index)
        if w is not None:
            return w
        var = pdo.od_variable(self.node, index, sub)
        store = self.node.data_store

        def put(v: Any) -> None:
            store.setdefault(index, {})[sub] = var.encode_raw(v)
        return put

    def _setup_pdos(self) -> None:
        """The valid PDOs of the dictionary now, with their readers and writers (the
        controlword written last, after the target it goes with)."""
        try:
            rpdos, tpdos = pdo.read_pdos(self.node)
        except SdoAbortedError:
            rpdos, tpdos = [], []
        for rp in rpdos:
            order = sorted(range(len(rp.entries)), key=lambda i: rp.entries[i] == (0x6040, 0))
            rp.setters = [(i, self._writer(*rp.entries[i])) for i in order]
        for t in tpdos:
            t.getters = [self._reader(*e) for e in t.entries]
        self._rpdos, self._tpdos = rpdos, tpdos
        self._rx = {rp.cob_id: rp for rp in rpdos}
        self._deadlines = [rp for rp in rpdos if rp.deadline_ns]
        self._event_tpdos = [t for t in tpdos if not t.synchronous]
        self._sync_tpdos = [t for t in tpdos if t.synchronous]
        self._sw_tpdos = [t for t in tpdos if (0x6041, 0) in t.entries
                          or (0x6061, 0) in t.entries]
        self._tpdo_cobs = {t.cob_id for t in tpdos}
        self._sync_count = 0

    def _on_rpdo(self, rp: pdo.Rpdo, data: bytearray) -> None:
        if len(data) < rp.codec.size:           # not processed (CiA 301: EMCY 8210h)
            if self.errors.raise_(EMCY_PDO_LENGTH, fault=False):
                self._emcy(EMCY_PDO_LENGTH)
            return
        if EMCY_PDO_LENGTH in self.errors.codes and self.errors.clear(EMCY_PDO_LENGTH):
            self._emcy(0)
        vals = rp.codec.unpack_from(data)
        rp.last_rx_ns, rp.timed_out = self._now_ns, False
        if rp.synchronous:
            rp.pending = vals
        else:
            for i, put in rp.setters:
                put(vals[i])

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self._nmt != OPERATIONAL:
            return
        for rp in self._rpdos:
            vals = rp.pending
            if vals is not None:
                rp.pending = None
                for i, put in rp.setters:
                    put(vals[i])
        self._sync_count += 1
        for t in self._sync_tpdos:
            if (t.event if t.trans_type == 0 else self._sync_count % t.trans_type == 0):
                self._send_tpdo(t)

    def _send_tpdo(self, t: pdo.Tpdo) -> None:
        t.event, t.last_tx_ns = False, self._now_ns
        if t.event_ns:
            t.next_timer_ns = self._now_ns + t.event_ns
        if not self._tx_fast and self._tx_dropped():
            return
        if self._no_feedback:
            self.counters.tx_dropped += 1
            return
        self._send_out(Frame(arbitration_id=t.cob_id, is_extended_id=False,
                             data=t.codec.pack(*[g() for g in t.getters]),
                             timestamp=self._now_ns * 1e-9))

    def _event_pdos(self, now_ns: int) -> None:
        """Event-driven TPDOs: on a new statusword or mode display (after the inhibit
        time), and on their event timer."""
        sw = self.power.statusword(now_ns) | self.power.mode << 16
        if sw != self._sw:
            self._sw = sw
            for t in self._sw_tpdos:
                t.event = True
        for t in self._event_tpdos:
            last, nxt = t.last_tx_ns, t.next_timer_ns
            if (t.event and (last is None or now_ns - last >= t.inhibit_ns)) or (
                    nxt is not None and now_ns >= nxt):
                self._send_tpdo(t)



__all__ = ["PdoRunMixin"]
