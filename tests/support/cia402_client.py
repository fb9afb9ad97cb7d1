"""The client side of the CiA 402 conformance suite (:mod:`tests.support.cia402_conformance`):
canopen's network with a recorder of every frame, fresh drives reset by NMT, and the
values of CiA 301 / CiA 402 and the shipped EDS the clauses are judged by, restated
here (a second specification), never read from the simulator."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from canopen.sdo.exceptions import SdoAbortedError

from firmware_bridge.can.cia402.od import SHIPPED_DIR

EDS = str(SHIPPED_DIR / "generic_velocity_drive.eds")
NODE, FAULTY = 1, 2          # node 2 runs with error:emcy_code=0x2310 (a current error)
FAULTY_CODE = 0x2310
# CiA 301: NMT commands, heartbeat states
START, STOP, PRE_OP, RESET_NODE, RESET_COMM = 0x01, 0x02, 0x80, 0x81, 0x82
HB_STOPPED, HB_OPERATIONAL, HB_PRE_OPERATIONAL = 0x04, 0x05, 0x7F
# CiA 402: controlword commands; statusword state coding (mask, value)
SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, FAULT_RESET = (
    0x06, 0x07, 0x0F, 0x00, 0x02, 0x80)
HALT = 0x100
STATES = {"SOD": (0x4F, 0x40), "RTSO": (0x6F, 0x21), "SO": (0x6F, 0x23), "OE": (0x6F, 0x27),
          "QSA": (0x6F, 0x07), "FAULT": (0x4F, 0x08)}
REMOTE, TARGET_REACHED, BIT12 = 0x0200, 0x0400, 0x1000
# CiA 301 SDO abort codes
A_READ_ONLY, A_NO_OBJECT, A_NO_SUB = 0x06010002, 0x06020000, 0x06090011
A_NOT_MAPPABLE, A_PDO_LENGTH, A_LENGTH = 0x06040041, 0x06040042, 0x06070010
A_VALUE_RANGE, A_DEVICE_STATE = 0x06090030, 0x08000022
# CiA 301: EMCY codes and error register bits (1001h)
EMCY_RPDO_TIMEOUT, REG_GENERIC, REG_CURRENT, REG_COMMUNICATION = 0x8250, 0x01, 0x02, 0x10
# the shipped EDS's defaults
PDO_NOT_VALID = 0x8000_0000
DEFAULTS = {(0x6060, 0): 0, (0x605A, 0): 2, (0x1400, 5): 0, (0x1017, 0): 0, (0x1800, 5): 0}
LATENCY_S = 0.005            # a frame from the drives to the client, at most
WAIT_S = 5.0                 # generous: the machine may be loaded


@dataclass(frozen=True)
class Seen:
    """One frame on the bus: arrival (monotonic s), COB-ID, payload."""

    t: float
    cob: int
    data: bytes


class Recorder(can.Listener):
    """Every frame the client's network receives, for black-box checks."""

    def __init__(self) -> None:
        self.frames: list[Seen] = []
        self._cv = threading.Condition()

    def on_message_received(self, msg: can.Message) -> None:
        with self._cv:
            self.frames.append(Seen(time.monotonic(), msg.arbitration_id, bytes(msg.data)))
            self._cv.notify_all()

    def since(self, t0: float, cob: int) -> list[Seen]:
        with self._cv:
            return [s for s in self.frames if s.t >= t0 and s.cob == cob]

    def wait(self, t0: float, cob: int, ok: Callable[[bytes], bool] = lambda d: True,
             timeout_s: float = WAIT_S) -> Seen | None:
        """The first frame of ``cob`` since ``t0`` whose payload is ``ok`` (None: none
        within ``timeout_s``)."""
        end = time.monotonic() + timeout_s
        with self._cv:
            while True:
                for s in self.frames:
                    if s.t >= t0 and s.cob == cob and ok(s.data):
                        return s
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)


def in_state(sw: int, name: str) -> bool:
    mask, value = STATES[name]
    return sw & mask == value


class Bench:
    """The client side: canopen's network on the bus, a recorder, fresh drives."""

    def __init__(self, net: canopen.Network, rec: Recorder) -> None:
        self.net, self.rec = net, rec

    def nmt(self, command: int, node_id: int) -> float:
        t0 = time.monotonic()
        self.net.send_message(0, bytes((command, node_id)))
        return t0

    def fresh(self, node_id: int = NODE, heartbeat_ms: int = 20) -> BaseNode402:
        """Reset the drive by NMT (every object back to its default), wait for its
        boot-up, and give it a heartbeat: a BaseNode402 for it, Pre-operational."""
        if node_id in self.net:
            del self.net[node_id]
        node = BaseNode402(node_id, EDS)
        node.TIMEOUT_SWITCH_STATE_FINAL = node.TIMEOUT_SWITCH_STATE_SINGLE = 3.0
        node.TIMEOUT_CHECK_TPDO = node.TIMEOUT_SWITCH_OP_MODE = 2.0
        node.sdo.RESPONSE_TIMEOUT = 2.0
        self.net.add_node(node)
        t0 = self.nmt(RESET_NODE, node_id)
        assert self.rec.wait(t0, 0x700 + node_id, lambda d: d == b"\x00"), "no boot-up"
        if heartbeat_ms:
            t1 = time.monotonic()
            node.sdo[0x1017].raw = heartbeat_ms
            assert self.heartbeat(node_id, t1) == HB_PRE_OPERATIONAL   # seen, then on
        return node

    def setup(self, node: BaseNode402) -> None:
        """canopen's ``setup_402_state_machine`` (the PDO maps read by SDO). A bus that
        echoes the client's own frames (udp_multicast) would feed its RPDOs back to
        canopen, which then takes them for periodic and stops sending them on a
        change: the RPDO maps do not listen."""
        node.setup_402_state_machine()
        for m in node.rpdo.map.values():
            if m.cob_id is not None and m.on_message in self.net.subscribers.get(m.cob_id, []):
                self.net.unsubscribe(m.cob_id, m.on_message)
            m.period = None

    def heartbeat(self, node_id: int, t0: float) -> int | None:
        """The first heartbeat state, not the boot-up, sent at least :data:`LATENCY_S`
        after ``t0`` (one sent before a command was served may still be on its way)."""
        s = self.rec.wait(t0 + LATENCY_S, 0x700 + node_id, lambda d: d != b"\x00")
        return None if s is None else s.data[0]

    def start(self, node: BaseNode402) -> None:
        t0 = self.nmt(START, node.id)
        assert self.heartbeat(node.id, t0) == HB_OPERATIONAL

    def sw(self, node: BaseNode402) -> int:
        """The statusword read by SDO."""
        return int(node.sdo[0x6041].raw)

    def cw(self, node: BaseNode402, *words: int, settle_s: float = 0.05) -> int:
        """Controlwords written by SDO, one after the other; the statusword after."""
        for w in words:
            node.sdo[0x6040].raw = w
            time.sleep(settle_s)
        return self.sw(node)

    def until(self, pred: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.02)
        return pred()

    def running(self, node: BaseNode402, target: int = 300) -> None:
        """Operational, profile velocity, Operation enabled (by SDO), at ``target`` rpm."""
        node.sdo[0x6060].raw = 3
        self.start(node)
        assert in_state(self.cw(node, SHUTDOWN, ENABLE), "OE")
        node.sdo[0x60FF].raw = target
        assert self.until(lambda: abs(node.sdo[0x606C].raw - target) <= 10), "not at speed"


def abort_code(fn: Callable[[], Any]) -> int:
    """The SDO abort code ``fn`` raises."""
    with pytest.raises(SdoAbortedError) as err:
        fn()
    return int(err.value.code)


def emcys(rec: Recorder, t0: float, node_id: int) -> list[tuple[int, int]]:
    """(code, error register) of every EMCY of the node since ``t0``."""
    return [(int.from_bytes(s.data[:2], "little"), s.data[2])
            for s in rec.since(t0, 0x80 + node_id) if len(s.data) == 8]


__all__ = ["A_DEVICE_STATE", "A_LENGTH", "A_NOT_MAPPABLE", "A_NO_OBJECT", "A_NO_SUB", "A_PDO_LENGTH", "A_READ_ONLY", "A_VALUE_RANGE", "BIT12", "DEFAULTS", "DISABLE_VOLTAGE", "EDS", "EMCY_RPDO_TIMEOUT", "ENABLE", "FAULTY", "FAULTY_CODE", "FAULT_RESET", "HALT", "HB_OPERATIONAL", "HB_PRE_OPERATIONAL", "HB_STOPPED", "LATENCY_S", "NODE", "PDO_NOT_VALID", "PRE_OP", "QUICK_STOP", "REG_COMMUNICATION", "REG_CURRENT", "REG_GENERIC", "REMOTE", "RESET_COMM", "RESET_NODE", "SHUTDOWN", "START", "STATES", "STOP", "SWITCH_ON", "TARGET_REACHED", "WAIT_S", "Bench", "Recorder", "Seen", "abort_code", "emcys", "in_state"]
