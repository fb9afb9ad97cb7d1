"""CiA 301 / CiA 402 conformance of the simulated drive, judged by canopen's own CiA 402
client (``canopen.profiles.p402.BaseNode402``, a ``RemoteNode``: its SDO client, NMT
master, EMCY consumer and PDO maps) in real time over the bus, black box.

One contract, :class:`Cia402Conformance`; a subclass says how the two drives run
(``start_drives``: node 1 conformant, node 2 with a current error, EMCY 2310h from
boot) and on which bus (``bus_kwargs``): in this process on ``virtual``, or as
``hil drive-sim --protocol cia402`` on ``udp_multicast``. Each test is named after
the clause it checks and starts from a drive reset by NMT (so it depends on no other
test). The expected values are restated here from CiA 301 / CiA 402 and the shipped
EDS (a second specification), never read from the simulator.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager
from typing import Any, ClassVar

import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from canopen.sdo.exceptions import SdoCommunicationError

from tests.support.cia402_client import (
    A_DEVICE_STATE,
    A_LENGTH,
    A_NO_OBJECT,
    A_NO_SUB,
    A_NOT_MAPPABLE,
    A_PDO_LENGTH,
    A_READ_ONLY,
    A_VALUE_RANGE,
    BIT12,
    DEFAULTS,
    DISABLE_VOLTAGE,
    EMCY_RPDO_TIMEOUT,
    ENABLE,
    FAULT_RESET,
    FAULTY,
    FAULTY_CODE,
    HALT,
    HB_OPERATIONAL,
    HB_PRE_OPERATIONAL,
    HB_STOPPED,
    NODE,
    PDO_NOT_VALID,
    PRE_OP,
    QUICK_STOP,
    REG_COMMUNICATION,
    REG_CURRENT,
    REG_GENERIC,
    REMOTE,
    RESET_COMM,
    SHUTDOWN,
    START,
    STOP,
    SWITCH_ON,
    TARGET_REACHED,
    Bench,
    Recorder,
    abort_code,
    emcys,
    in_state,
)


class Cia402Conformance:
    """The clauses (see the module); a subclass provides :meth:`start_drives` and
    :meth:`bus_kwargs`."""

    #: the drive-sim fault of node 2 (the right drive): a current error from boot
    FAULTS: ClassVar[tuple[str, ...]] = (f"error:emcy_code={FAULTY_CODE:#x}@right",)

    def bus_kwargs(self) -> dict[str, Any]:
        raise NotImplementedError

    def start_drives(self, bus_kwargs: dict[str, Any]) -> AbstractContextManager[None]:
        raise NotImplementedError

    @pytest.fixture(scope="class")
    @classmethod
    def bench(cls) -> Iterator[Bench]:
        self = cls()
        kwargs = self.bus_kwargs()
        with self.start_drives(kwargs):
            rec = Recorder()
            net = canopen.Network()
            net.listeners.append(rec)
            net.connect(**kwargs)
            try:
                yield Bench(net, rec)
            finally:
                net.sync.stop()
                net.disconnect()

    # -- NMT (CiA 301 §7.2.8) ----------------------------------------------------------
    def test_nmt_reset_node_boots_up_then_preop(self, bench: Bench) -> None:
        node = bench.fresh(heartbeat_ms=0)
        t0 = time.monotonic()
        time.sleep(0.2)
        assert bench.rec.since(t0, 0x701) == []   # 1017h back to 0: no heartbeat
        node.sdo[0x1017].raw = 20
        assert bench.heartbeat(NODE, t0) == HB_PRE_OPERATIONAL

    def test_nmt_reset_node_restores_every_default(self, bench: Bench) -> None:
        node = bench.fresh()
        for (index, sub), value in {(0x6060, 0): 3, (0x605A, 0): 6, (0x1400, 5): 77}.items():
            (node.sdo[index] if not sub else node.sdo[index][sub]).raw = value
        bench.fresh(heartbeat_ms=0)
        node = bench.net[NODE]
        for (index, sub), value in DEFAULTS.items():
            got = (node.sdo[index] if not sub else node.sdo[index][sub]).raw
            assert got == value, f"{index:04X}h:{sub:02X} = {got}, default {value}"

    def test_nmt_reset_communication_restores_only_the_communication_area(
            self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x6060].raw = 3
        node.sdo[0x605A].raw = 6
        node.sdo[0x1400][5].raw = 77
        t0 = bench.nmt(RESET_COMM, NODE)
        assert bench.rec.wait(t0, 0x701, lambda d: d == b"\x00"), "no boot-up"
        assert node.sdo[0x1400][5].raw == 0 and node.sdo[0x1017].raw == 0   # 1000h-1FFFh
        assert node.sdo[0x6060].raw == 3 and node.sdo[0x605A].raw == 6        # kept

    def test_nmt_state_in_the_heartbeat(self, bench: Bench) -> None:
        bench.fresh()
        for command, state in ((START, HB_OPERATIONAL), (STOP, HB_STOPPED),
                               (PRE_OP, HB_PRE_OPERATIONAL), (START, HB_OPERATIONAL),
                               (PRE_OP, HB_PRE_OPERATIONAL)):
            t0 = bench.nmt(command, NODE)
            time.sleep(0.03)
            assert bench.heartbeat(NODE, t0 + 0.03) == state, hex(command)

    def test_nmt_stopped_serves_no_sdo(self, bench: Bench) -> None:
        node = bench.fresh()
        t0 = bench.nmt(STOP, NODE)
        assert bench.heartbeat(NODE, t0) == HB_STOPPED
        node.sdo.RESPONSE_TIMEOUT, node.sdo.MAX_RETRIES = 0.3, 1   # one request, no retry
        with pytest.raises(SdoCommunicationError):
            node.sdo.upload(0x6041, 0)
        node.sdo.RESPONSE_TIMEOUT = 2.0
        t0 = bench.nmt(PRE_OP, NODE)
        assert bench.heartbeat(NODE, t0) == HB_PRE_OPERATIONAL
        assert in_state(bench.sw(node), "SOD")

    def test_nmt_pdos_only_in_operational(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x1800][5].raw = 10          # TPDO1 every 10 ms
        bench.setup(node)
        t0 = time.monotonic()
        node.rpdo[1][0x6040].raw = SHUTDOWN
        node.rpdo[1].transmit()               # an RPDO in Pre-operational: not processed
        time.sleep(0.2)
        assert bench.rec.since(t0, 0x181) == [] and in_state(bench.sw(node), "SOD")
        bench.start(node)
        t1 = time.monotonic()
        time.sleep(0.2)
        assert len(bench.rec.since(t1, 0x181)) >= 5
        node.rpdo[1].transmit()               # now it is
        assert bench.until(lambda: in_state(node.statusword, "RTSO"))

    @pytest.mark.parametrize("command", [STOP, PRE_OP])
    def test_nmt_leaving_operational_aborts_the_connection_6007h(
            self, bench: Bench, command: int) -> None:
        """6007h = 3 (the shipped EDS): quick stop, then Switch on disabled (605Ah = 2)."""
        node = bench.fresh()
        bench.running(node)
        bench.nmt(command, NODE)
        time.sleep(0.1)
        bench.nmt(PRE_OP, NODE)               # SDO again (Stopped serves none)
        assert bench.until(lambda: abs(node.sdo[0x606C].raw) <= 2), "the motor still turns"
        assert bench.until(lambda: in_state(bench.sw(node), "SOD"))   # then transition 12

    def test_nmt_reset_node_while_running_powers_off(self, bench: Bench) -> None:
        node = bench.fresh()
        bench.running(node)
        bench.fresh()
        node = bench.net[NODE]
        assert in_state(bench.sw(node), "SOD")                 # the application restarted
        v0 = abs(node.sdo[0x606C].raw)
        assert bench.until(lambda: abs(node.sdo[0x606C].raw) < max(v0 - 5, 1))   # coasting
        assert node.sdo[0x60FF].raw == 0 and node.sdo[0x6060].raw == 0

    # -- SDO (CiA 301 §7.2.4) ----------------------------------------------------------
    def test_sdo_reads_are_the_drives_live_values(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x1800][5].raw = 10
        bench.setup(node)
        bench.running(node, target=300)
        sw = bench.sw(node)
        assert in_state(sw, "OE") and in_state(node.statusword, "OE")
        assert abs(node.sdo[0x606C].raw - 300) <= 10
        assert abs(node.tpdo_values[0x606C] - node.sdo[0x606C].raw) <= 10
        assert node.sdo[0x6061].raw == 3 and node.sdo[0x60FF].raw == 300
        assert node.sdo[0x6040].raw == ENABLE
        assert node.sdo[0x1001].raw == 0 and node.sdo[0x603F].raw == 0

    def test_sdo_writes_act_on_the_drive(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x6060].raw = 3
        assert in_state(bench.cw(node, SHUTDOWN), "RTSO")    # in Pre-operational, by SDO
        assert in_state(bench.cw(node, ENABLE), "OE")
        node.sdo[0x60FF].raw = -200
        assert bench.until(lambda: abs(node.sdo[0x606C].raw + 200) <= 10)

    def test_sdo_abort_read_only_object(self, bench: Bench) -> None:
        node = bench.fresh()
        for index in (0x6041, 0x6061, 0x1001, 0x606C):
            assert abort_code(lambda i=index: setattr(node.sdo[i], "raw", 0)) == A_READ_ONLY

    def test_sdo_abort_object_or_subindex_does_not_exist(self, bench: Bench) -> None:
        node = bench.fresh()
        assert abort_code(lambda: node.sdo.upload(0x2000, 0)) == A_NO_OBJECT
        assert abort_code(lambda: node.sdo.upload(0x1018, 7)) == A_NO_SUB

    def test_sdo_abort_value_range(self, bench: Bench) -> None:
        node = bench.fresh()
        # 6502h = 0x104: profile velocity and cyclic synchronous velocity only
        assert abort_code(lambda: setattr(node.sdo[0x6060], "raw", 1)) == A_VALUE_RANGE
        assert abort_code(lambda: setattr(node.sdo[0x605A], "raw", 9)) == A_VALUE_RANGE
        assert abort_code(lambda: setattr(node.sdo[0x1029][1], "raw", 3)) == A_VALUE_RANGE
        assert node.sdo[0x6060].raw == 0 and node.sdo[0x605A].raw == 2   # nothing stored

    def test_sdo_abort_length_of_the_data_type(self, bench: Bench) -> None:
        node = bench.fresh()
        assert abort_code(lambda: node.sdo.download(0x6040, 0, b"\x06\x00\x00\x00")) == A_LENGTH

    # -- PDO mapping (CiA 301 §7.5.2.36) -------------------------------------------------
    def _unmapped(self, node: BaseNode402, comm: int, mapping: int) -> None:
        rec = node.sdo[comm]
        rec[1].raw = rec[1].raw | PDO_NOT_VALID
        node.sdo[mapping][0].raw = 0

    def test_pdo_mapping_refuses_an_object_that_cannot_be_mapped(self, bench: Bench) -> None:
        node = bench.fresh()
        self._unmapped(node, 0x1800, 0x1A00)
        assert abort_code(lambda: setattr(node.sdo[0x1A00][1], "raw", 0x10170010)) == (
            A_NOT_MAPPABLE)                    # 1017h: PDOMapping=0

    def test_pdo_mapping_refuses_the_wrong_direction_or_length(self, bench: Bench) -> None:
        node = bench.fresh()
        self._unmapped(node, 0x1400, 0x1600)
        assert abort_code(lambda: setattr(node.sdo[0x1600][1], "raw", 0x60410010)) == (
            A_NOT_MAPPABLE)                    # the statusword into an RPDO: read-only
        assert abort_code(lambda: setattr(node.sdo[0x1600][1], "raw", 0x60400008)) == (
            A_NOT_MAPPABLE)                    # 8 of the controlword's 16 bits

    def test_pdo_mapping_refuses_more_than_64_bits(self, bench: Bench) -> None:
        node = bench.fresh()
        self._unmapped(node, 0x1800, 0x1A00)
        for sub, entry in enumerate((0x606C0020, 0x60640020, 0x60410010), start=1):
            node.sdo[0x1A00][sub].raw = entry
        assert abort_code(lambda: setattr(node.sdo[0x1A00][0], "raw", 3)) == A_PDO_LENGTH
        node.sdo[0x1A00][0].raw = 2           # 64 bits fit

    def test_pdo_mapping_refuses_a_remap_while_the_pdo_is_valid(self, bench: Bench) -> None:
        node = bench.fresh()                  # TPDO1 valid by default
        assert abort_code(lambda: setattr(node.sdo[0x1A00][0], "raw", 0)) == A_DEVICE_STATE
        assert abort_code(lambda: setattr(node.sdo[0x1A00][1], "raw", 0x60640020)) == (
            A_DEVICE_STATE)
        node.sdo[0x1800][1].raw = PDO_NOT_VALID | 0x181
        assert abort_code(lambda: setattr(node.sdo[0x1A00][1], "raw", 0x60640020)) == (
            A_DEVICE_STATE)                    # entries only while the count is 0
        assert abort_code(lambda: setattr(node.sdo[0x1800][1], "raw", 0x181 | 1 << 20)) == (
            A_VALUE_RANGE)                     # COB-ID bits 11..29 set

    def test_pdo_remap_by_the_standard_procedure_takes_effect(self, bench: Bench) -> None:
        node = bench.fresh()
        node.tpdo.read()
        tp = node.tpdo[1]
        tp.clear()
        tp.add_variable(0x6041)
        tp.add_variable(0x6061)
        tp.trans_type, tp.event_timer, tp.enabled = 255, 10, True
        tp.save()                              # canopen's own remapping sequence
        node.sdo[0x6060].raw = 9
        t0 = time.monotonic()
        bench.start(node)
        s = bench.rec.wait(t0, 0x181)
        assert s is not None and len(s.data) == 3 and s.data[2] == 9   # 6041h, 6061h

    # -- RPDO deadline (CiA 301 §7.5.2.35, event timer of an RPDO) ----------------------
    def _deadline(self, bench: Bench, node: BaseNode402, ms: int = 100) -> float:
        node.sdo[0x1400][5].raw = ms
        bench.setup(node)
        bench.start(node)
        t0 = time.monotonic()
        node.rpdo[1][0x6040].raw = DISABLE_VOLTAGE
        node.rpdo[1].transmit()               # one RPDO, then silence
        return t0

    def test_rpdo_deadline_monitored_in_every_power_state(self, bench: Bench) -> None:
        node = bench.fresh()
        t0 = self._deadline(bench, node)      # Switch on disabled, not Operation enabled
        s = bench.rec.wait(t0, 0x81, lambda d: d[:2] == EMCY_RPDO_TIMEOUT.to_bytes(2, "little"))
        assert s is not None, "no EMCY 8250h"
        assert s.t - t0 >= 0.09 and s.data[2] == REG_GENERIC | REG_COMMUNICATION
        assert node.sdo[0x1001].raw == REG_GENERIC | REG_COMMUNICATION
        assert node.sdo[0x603F].raw == EMCY_RPDO_TIMEOUT
        assert in_state(bench.sw(node), "FAULT")

    def test_rpdo_deadline_starts_at_the_first_rpdo(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x1400][5].raw = 50
        t0 = time.monotonic()
        bench.start(node)
        time.sleep(0.3)
        assert emcys(bench.rec, t0, NODE) == [] and in_state(bench.sw(node), "SOD")

    def test_rpdo_deadline_not_monitored_outside_operational(self, bench: Bench) -> None:
        node = bench.fresh()
        t0 = self._deadline(bench, node)
        bench.nmt(PRE_OP, NODE)
        time.sleep(0.3)
        assert emcys(bench.rec, t0, NODE) == []

    @pytest.mark.parametrize("behaviour,state", [(0, HB_PRE_OPERATIONAL), (2, HB_STOPPED)])
    def test_rpdo_timeout_changes_nmt_as_1029h_says(self, bench: Bench, behaviour: int,
                                                     state: int) -> None:
        node = bench.fresh()
        node.sdo[0x1029][1].raw = behaviour
        t0 = self._deadline(bench, node)
        s = bench.rec.wait(t0, 0x81)
        assert s is not None and s.data[:2] == b"\x50\x82"
        assert bench.heartbeat(NODE, s.t + 0.03) == state

    def test_fault_reset_rising_edge_clears_the_error(self, bench: Bench) -> None:
        node = bench.fresh()
        t0 = self._deadline(bench, node)
        assert bench.rec.wait(t0, 0x81)
        t1 = time.monotonic()
        assert in_state(bench.cw(node, DISABLE_VOLTAGE, FAULT_RESET), "SOD")   # transition 15
        assert bench.rec.wait(t1, 0x81, lambda d: d[:3] == b"\x00\x00\x00"), "no error reset"
        assert node.sdo[0x1001].raw == 0 and node.sdo[0x603F].raw == 0

    # -- the power state machine (CiA 402-2 §6.3) -----------------------------------------
    def test_power_state_machine_driven_by_basenode402(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x1800][5].raw = 10           # periodic TPDO1: canopen waits on it
        bench.setup(node)
        node.op_mode = "PROFILED VELOCITY"
        assert node.op_mode == "PROFILED VELOCITY"
        bench.start(node)
        for target in ("READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED",
                       "SWITCHED ON", "READY TO SWITCH ON", "OPERATION ENABLED",
                       "SWITCH ON DISABLED"):
            node.state = target                # canopen walks the transition table
            assert node.state == target
            assert node.statusword & REMOTE    # bit 9 in every state

    def test_switch_on_and_enable_operation_take_transitions_3_and_4_at_once(
            self, bench: Bench) -> None:
        node = bench.fresh()
        bench.setup(node)
        node.sdo[0x6060].raw = 3
        bench.start(node)
        node.controlword = SHUTDOWN
        assert bench.until(lambda: in_state(node.statusword, "RTSO"))
        t0 = time.monotonic()
        node.controlword = ENABLE              # one frame: 3 + 4
        s = bench.rec.wait(t0, 0x181)
        assert s is not None and in_state(int.from_bytes(s.data[:2], "little"), "OE")

    #: from each state (605Ah = 6: Quick stop active stays), each command → the state
    TABLE: ClassVar[dict[tuple[str, int], str]] = {
        ("SOD", SHUTDOWN): "RTSO", ("SOD", SWITCH_ON): "SOD", ("SOD", ENABLE): "SOD",
        ("SOD", DISABLE_VOLTAGE): "SOD", ("SOD", QUICK_STOP): "SOD",
        ("RTSO", SHUTDOWN): "RTSO", ("RTSO", SWITCH_ON): "SO", ("RTSO", ENABLE): "OE",
        ("RTSO", DISABLE_VOLTAGE): "SOD", ("RTSO", QUICK_STOP): "SOD",
        ("SO", SHUTDOWN): "RTSO", ("SO", SWITCH_ON): "SO", ("SO", ENABLE): "OE",
        ("SO", DISABLE_VOLTAGE): "SOD", ("SO", QUICK_STOP): "SOD",
        ("OE", SHUTDOWN): "RTSO", ("OE", SWITCH_ON): "SO", ("OE", ENABLE): "OE",
        ("OE", DISABLE_VOLTAGE): "SOD", ("OE", QUICK_STOP): "QSA",
        ("QSA", SHUTDOWN): "QSA", ("QSA", SWITCH_ON): "QSA", ("QSA", ENABLE): "OE",
        ("QSA", DISABLE_VOLTAGE): "SOD", ("QSA", QUICK_STOP): "QSA",
    }
    PATHS: ClassVar[dict[str, tuple[int, ...]]] = {
        "SOD": (DISABLE_VOLTAGE,), "RTSO": (DISABLE_VOLTAGE, SHUTDOWN),
        "SO": (DISABLE_VOLTAGE, SHUTDOWN, SWITCH_ON), "OE": (DISABLE_VOLTAGE, SHUTDOWN, ENABLE),
        "QSA": (DISABLE_VOLTAGE, SHUTDOWN, ENABLE, QUICK_STOP)}

    def test_every_command_from_every_state(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x6060].raw = 3
        node.sdo[0x605A].raw = 6
        for (start, command), want in self.TABLE.items():
            assert in_state(bench.cw(node, *self.PATHS[start], settle_s=0.02), start), start
            sw = bench.cw(node, command)
            assert in_state(sw, want), f"{start} + {command:#04x}: {sw:#06x}, expected {want}"

    def test_quick_stop_option_2_ramps_then_switch_on_disabled(self, bench: Bench) -> None:
        node = bench.fresh()
        bench.running(node, target=1000)
        node.sdo[0x6040].raw = QUICK_STOP
        sw, v = bench.sw(node), node.sdo[0x606C].raw
        assert in_state(sw, "QSA") and v > 100                  # ramping down
        assert bench.until(lambda: in_state(bench.sw(node), "SOD"))   # transition 12
        assert abs(node.sdo[0x606C].raw) <= 2

    # -- the statusword's bits 9, 10, 12 (CiA 402-2 §6.3.1.4) ---------------------------
    def test_statusword_bits_10_and_12_in_profile_velocity(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x6060].raw = 3
        bench.start(node)
        assert bench.cw(node, SHUTDOWN, ENABLE) & BIT12        # speed = 0
        node.sdo[0x60FF].raw = 600
        time.sleep(0.05)
        sw = bench.sw(node)
        assert not sw & BIT12 and not sw & TARGET_REACHED      # moving, not there yet
        assert bench.until(lambda: bool(bench.sw(node) & TARGET_REACHED))
        assert not bench.sw(node) & BIT12
        node.sdo[0x6040].raw = ENABLE | HALT                   # halt: to standstill
        assert bench.until(lambda: bench.sw(node) & (BIT12 | TARGET_REACHED) == (
            BIT12 | TARGET_REACHED))

    def test_statusword_bit_12_target_used_in_cyclic_sync_velocity(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x6060].raw = 9
        bench.net.sync.start(0.005)
        try:
            bench.start(node)
            assert not bench.cw(node, SHUTDOWN, SWITCH_ON) & BIT12    # not following
            assert bench.cw(node, ENABLE) & BIT12                      # the target is the input
            assert not bench.sw(node) & TARGET_REACHED                 # not defined in csv
        finally:
            bench.net.sync.stop()

    # -- TPDO transmission (CiA 301 §7.5.2.35) --------------------------------------------
    def test_tpdo_255_without_event_timer_sent_on_a_statusword_change(
            self, bench: Bench) -> None:
        node = bench.fresh()                  # 1800h: type 255, event timer 0 (defaults)
        node.sdo[0x6060].raw = 3
        bench.start(node)
        time.sleep(0.1)
        t0 = time.monotonic()
        time.sleep(0.2)
        assert bench.rec.since(t0, 0x181) == []              # nothing changes: none
        t1 = time.monotonic()
        node.sdo[0x6040].raw = SHUTDOWN
        s = bench.rec.wait(t1, 0x181)
        assert s is not None and in_state(int.from_bytes(s.data[:2], "little"), "RTSO")

    def test_tpdo_event_timer_sets_the_period(self, bench: Bench) -> None:
        node = bench.fresh()
        node.sdo[0x1800][5].raw = 20
        bench.start(node)
        t0 = time.monotonic()
        time.sleep(0.5)
        assert 15 <= len(bench.rec.since(t0, 0x181)) <= 30     # 25 at 20 ms

    def test_tpdo_synchronous_every_nth_sync(self, bench: Bench) -> None:
        node = bench.fresh()
        self._unmapped(node, 0x1800, 0x1A00)
        node.sdo[0x1A00][1].raw = 0x60410010
        node.sdo[0x1A00][0].raw = 1
        node.sdo[0x1800][2].raw = 2            # every 2nd SYNC
        node.sdo[0x1800][1].raw = 0x181
        bench.start(node)
        t0 = time.monotonic()
        bench.net.sync.start(0.01)
        time.sleep(0.6)
        bench.net.sync.stop()
        seen = bench.rec.since(t0, 0x181)      # one on every 2nd SYNC: 20 ms apart
        gaps = sorted(b.t - a.t for a, b in itertools.pairwise(seen))
        assert len(seen) >= 15 and 0.015 <= gaps[len(gaps) // 2] <= 0.03, gaps

    # -- EMCY and the error register 1001h (CiA 301 §7.2.7, §7.5.2.2) -------------------
    def test_emcy_error_register_follows_the_error_class(self, bench: Bench) -> None:
        t0 = time.monotonic()
        node = bench.fresh(FAULTY)            # a current error (2310h) from boot
        s = bench.rec.wait(t0, 0x80 + FAULTY)
        assert s is not None and s.data[:2] == FAULTY_CODE.to_bytes(2, "little")
        assert s.data[2] == REG_GENERIC | REG_CURRENT
        assert node.sdo[0x1001].raw == REG_GENERIC | REG_CURRENT
        assert node.sdo[0x603F].raw == FAULTY_CODE
        assert in_state(bench.cw(node, DISABLE_VOLTAGE, FAULT_RESET), "FAULT")  # still there


__all__ = ["Cia402Conformance"]
