"""Our own CiA 402 master (:class:`~firmware_bridge.can.cia402.Cia402Drives`) against the
same simulated drives the conformance suite judges with canopen's ``BaseNode402``
(:mod:`tests.support.cia402_conformance`), in simulated time on ``virtual``: what the
master verifies of what it asked for. Black box on the wire: a third bus on the channel
records every frame. One test per clause.

Constants are restated from CiA 301 / CiA 402, the shipped EDS and the vehicle file
(a second specification), not read from the implementation.
"""

from __future__ import annotations

import itertools
import logging
import uuid
from collections.abc import Iterator
from dataclasses import dataclass

import can
import numpy as np
import pytest

from firmware_bridge.can.cia402 import Cia402Drives
from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig, Cia402Identity
from firmware_bridge.config import VehicleConfig, load_vehicle
from firmware_bridge.faults import FaultKind
from hil.sim.cia402 import Cia402SimPair

VEHICLE = load_vehicle("qolo_cia402")
NODES = (1, 2)
TICK_NS = 2_000_000
NMT_START = 0x01
COB_RPDO1, COB_EMCY = 0x200, 0x080
EMCY_RPDO_TIMEOUT = 0x8250
#: the shipped EDS's 1018h: vendor-ID 0, product code 0x402, revision 1
SHIPPED_IDENTITY = (0x0, 0x402, 0x1)
#: the vehicle file's RPDO deadline (drive.command_watchdog_s): the master goes silent
#: for 1.6 s after a stop in the run the issue reports
SILENCE_S = 1.6


@dataclass
class Link:
    proto: Cia402Drives
    sims: Cia402SimPair
    wire: can.BusABC
    frames: list[tuple[int, int, bytes]]    # (t_ns, arbitration id, data) in send order

    def tick(self, t_ns: int) -> None:
        self.sims.tick(t_ns)
        self.proto.poll(t_ns)
        while (m := self.wire.recv(0)) is not None:
            self.frames.append((t_ns, m.arbitration_id, bytes(m.data)))

    def startup(self, max_ticks: int = 1500) -> tuple[object, int]:
        for i in range(max_ticks):
            t = i * TICK_NS
            self.sims.tick(t)
            st = self.proto.startup_step(t)
            while (m := self.wire.recv(0)) is not None:
                self.frames.append((t, m.arbitration_id, bytes(m.data)))
            if st.done:
                return st, t
        raise AssertionError("start-up neither ready nor failed")


def _link(vehicle: VehicleConfig) -> Iterator[Link]:
    ch = f"cia-master-{uuid.uuid4().hex}"
    a, b, w = (can.Bus(interface="virtual", channel=ch) for _ in range(3))
    try:
        yield Link(Cia402Drives(a, vehicle), Cia402SimPair(
            b, vehicle, rng=np.random.default_rng(0), tick_rate_hz=500), w, [])
    finally:
        for bus in (a, b, w):
            bus.shutdown()


@pytest.fixture
def link() -> Iterator[Link]:
    yield from _link(VEHICLE)


def _with_identity(vendor: int, product: int, revision: int | None) -> VehicleConfig:
    d = VEHICLE.drive
    assert isinstance(d, Cia402DriveConfig)
    ident = Cia402Identity(vendor_id=vendor, product_code=product, revision_number=revision)
    return VEHICLE.model_copy(update={"drive": d.model_copy(update={"identity": ident})})


def test_master_reads_back_6061h_and_refuses_a_drive_in_another_mode(
        link: Link, caplog: pytest.LogCaptureFixture) -> None:
    link.sims.set_fault("wrong_mode", "right", mode=1)     # boots in profile position
    with caplog.at_level(logging.ERROR, logger="firmware_bridge.can.cia402"):
        st, _ = link.startup()
    assert st.failed and st.cause is not None
    assert st.cause.kind is FaultKind.DRIVE_MODE_MISMATCH and st.cause.subject == "right"
    assert (st.cause.value, st.cause.bound) == (1, 3)      # displayed, asked for
    assert "6061h" in st.message
    assert len([r for r in caplog.records if r.levelno >= logging.ERROR]) == 1  # one line
    # never enabled: no NMT start, no RPDO to it
    assert not [x for x in link.frames if x[1] == 0 and x[2] == bytes((NMT_START, 2))]
    assert not [x for x in link.frames if x[1] == COB_RPDO1 + 2]
    assert link.sims.right.state is f.PowerState.SWITCH_ON_DISABLED


def test_master_checks_1018h_identity_against_the_vehicle_file() -> None:
    for link in _link(_with_identity(*SHIPPED_IDENTITY)):
        st, _ = link.startup()
        assert st.ready, st.message
    for link in _link(_with_identity(0x1234, 0x402, None)):
        st, _ = link.startup()
        assert st.failed and st.cause is not None
        assert st.cause.kind is FaultKind.DRIVE_IDENTITY_MISMATCH
        assert (st.cause.value, st.cause.bound) == (0, 0x1234)
        assert "1018h:01" in st.message
        assert not [x for x in link.frames if COB_RPDO1 < x[1] <= COB_RPDO1 + 2]


def test_master_sends_no_pdo_before_nmt_start(link: Link) -> None:
    st, _ = link.startup()
    assert st.ready, st.message
    for node in NODES:
        order = [i for i, (_, cob, data) in enumerate(link.frames)
                 if (cob == 0 and data == bytes((NMT_START, node))) or cob == COB_RPDO1 + node]
        assert order, node
        first = link.frames[order[0]]
        assert first[1] == 0, f"node {node}: an RPDO before its NMT start"


def test_master_keeps_its_rpdo_alive_after_a_stop_until_disabled(
        link: Link, caplog: pytest.LogCaptureFixture) -> None:
    st, t = link.startup()
    assert st.ready, st.message
    for i in range(1, 300):                                 # driving at 4 rad/s
        link.proto.command(4.0, 4.0, t + i * TICK_NS)
        link.tick(t + i * TICK_NS)
    t += 300 * TICK_NS
    link.frames.clear()
    with caplog.at_level(logging.INFO, logger="firmware_bridge.can.cia402"):
        link.proto.stop(t)
        n = round(SILENCE_S * 1e9 / TICK_NS)
        for i in range(1, n):
            link.tick(t + i * TICK_NS)
    for node, sim in zip(NODES, link.sims.drives, strict=True):
        rpdos = [x for x in link.frames if x[1] == COB_RPDO1 + node]
        gaps = [b[0] - a[0] for a, b in itertools.pairwise(rpdos)]
        assert len(rpdos) >= n - 2 and max(gaps) <= 2 * TICK_NS, node   # every tick
        assert {d[0] for _, _, d in rpdos} == {int(f.Controlword.QUICK_STOP)}
        assert sim.state is f.PowerState.SWITCH_ON_DISABLED
        assert not [x for x in link.frames if x[1] == COB_EMCY + node
                    and x[2][:2] == EMCY_RPDO_TIMEOUT.to_bytes(2, "little")]
    # the final statusword, one line per drive, once each drive is disabled
    lines = [r.getMessage() for r in caplog.records if "final statusword" in r.getMessage()]
    assert len(lines) == 2 and all("Switch on disabled" in m for m in lines), lines
