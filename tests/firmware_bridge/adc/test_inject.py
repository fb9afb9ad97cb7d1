"""The injection port (``inject``): format, counting and dropping garbage, the
stream's loss reaching the controller as a stale-sample fault and a safe stop, and
the seam's contract (tests/support/adc_contract.py) over loopback UDP."""

from __future__ import annotations

import math
import select
import socket
import struct
import time
from collections.abc import Mapping
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.adc import AdcSource, inject
from firmware_bridge.can.status import fault_kind_of
from firmware_bridge.clock import SimClock
from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.errors import AdcAddressError, AdcError
from firmware_bridge.faults import FaultKind
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from tests.support.adc_contract import AdcSourceContract

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
N = len(VEHICLE.channels)
NS = 1_000_000_000


class InjectPair:
    """An InjectAdc on a free loopback port and a socket that sends to it."""

    def __init__(self, n_channels: int = N) -> None:
        self.adc = inject.InjectAdc([f"c{i}" for i in range(n_channels)], "127.0.0.1:0", 0)
        self.addr = self.adc.bound_address
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, data: bytes) -> None:
        self.tx.sendto(data, self.addr)

    def close(self) -> None:
        self.adc.close()
        self.tx.close()


@pytest.fixture
def pair() -> InjectPair:
    p = InjectPair()
    yield p  # type: ignore[misc]
    p.close()


def test_a_valid_datagram_is_the_sample_with_its_time(pair: InjectPair) -> None:
    vals = tuple(float(i) * 10.5 for i in range(N))
    pair.send(inject.encode_datagram(7, 123_456_789, vals))
    s = pair.adc.read(200_000_000)
    assert s is not None and s.t_ns == 123_456_789 and s.values == vals
    assert pair.adc.counters.accepted == 1


def test_a_datagram_makes_the_socket_readable_and_a_held_back_one_says_when_it_is_due(
        pair: InjectPair) -> None:
    """The arrival descriptor the program's loop waits on, and the time of a sample sent
    while a read ran (stamped after it): the intent step is scheduled then."""
    fd = pair.adc.arrival_fd
    assert select.select([fd], [], [], 0)[0] == []
    vals = tuple(1.0 for _ in range(N))
    pair.send(inject.encode_datagram(0, 100, vals))
    pair.send(inject.encode_datagram(1, 900, vals))
    assert select.select([fd], [], [], 1.0)[0] == [fd]
    got = pair.adc.read(500)                       # the one at 900 ns is held back
    assert got is not None and got.t_ns == 100
    assert select.select([fd], [], [], 0)[0] == []  # the read drained the socket
    assert pair.adc.next_sample_ns(500) == 900 and pair.adc.next_sample_ns(900) is None
    got = pair.adc.read(900)
    assert got is not None and got.t_ns == 900 and pair.adc.next_sample_ns(0) is None


def test_the_header_layout_is_the_documented_one() -> None:
    d = inject.encode_datagram(0x01020304, -5, [1.0, 2.0])
    assert d[:2] == b"QI" and d[2] == 1 and d[3] == 2
    assert d[4:8] == bytes([4, 3, 2, 1]) and struct.unpack("<q", d[8:16]) == (-5,)
    assert struct.unpack("<2f", d[16:]) == (1.0, 2.0) and len(d) == 16 + 8


@pytest.mark.parametrize(("data", "counter"), [
    (b"", "bad_size"),
    (b"QI\x01", "bad_size"),
    (b"XX" + inject.encode_datagram(0, 0, [0.0] * N)[2:], "bad_magic"),
    (b"QI\x02" + inject.encode_datagram(0, 0, [0.0] * N)[3:], "bad_version"),
    (inject.encode_datagram(0, 0, [0.0] * (N - 1)), "bad_channel_count"),
    (inject.encode_datagram(0, 0, [0.0] * N) + b"\x00", "bad_size"),
    (inject.encode_datagram(0, 0, [0.0] * N)[:-1], "bad_size"),
    (inject.encode_datagram(0, 0, [math.nan] + [0.0] * (N - 1)), "non_finite"),
    (inject.encode_datagram(0, 0, [0.0] * (N - 1) + [math.inf]), "non_finite"),
])
def test_each_kind_of_bad_datagram_is_counted_and_dropped(
        pair: InjectPair, data: bytes, counter: str) -> None:
    pair.send(data)
    assert pair.adc.read(0) is None
    c = pair.adc.counters
    assert getattr(c, counter) == 1 and c.received == 1 and c.accepted == 0


def test_late_and_lost_samples(pair: InjectPair) -> None:
    z = [0.0] * N
    for seq, t in ((10, 1000), (9, 2000), (10, 3000), (13, 4000)):
        pair.send(inject.encode_datagram(seq, t, z))
    s = pair.adc.read(10_000)
    c = pair.adc.counters
    assert (c.accepted, c.out_of_order, c.lost) == (2, 2, 2)
    assert s is not None and s.t_ns == 4000   # the late ones never replace the newest


def test_sequence_wraps_around(pair: InjectPair) -> None:
    z = [0.0] * N
    pair.send(inject.encode_datagram(0xFFFFFFFF, 1, z))
    pair.send(inject.encode_datagram(0, 2, z))
    pair.adc.read(10)
    assert (pair.adc.counters.accepted, pair.adc.counters.lost) == (2, 0)


def test_a_port_in_use_is_refused_with_one_line(pair: InjectPair) -> None:
    host, port = pair.addr
    with pytest.raises(AdcError, match=r"cannot bind UDP 127.0.0.1:\d+: already in use"):
        inject.InjectAdc(VEHICLE.channels, f"{host}:{port}", 0)


def test_a_malformed_address_is_refused() -> None:
    with pytest.raises(AdcError, match="HOST:PORT"):
        inject.InjectAdc(VEHICLE.channels, "localhost", 0)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_ten_thousand_random_datagrams_never_crash_and_are_all_counted(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = InjectPair()
    try:
        sent = 0
        for _ in range(500):
            kind = rng.integers(0, 4)
            if kind == 0:      # pure noise of any length
                data = rng.bytes(int(rng.integers(0, 120)))
            elif kind == 1:    # a valid header with random values (NaN, inf, any float)
                raw = rng.bytes(4 * N)
                data = inject.HEADER.pack(b"QI", 1, N, int(rng.integers(0, 2**32)),
                                          int(rng.integers(-2**62, 2**62))) + raw
            elif kind == 2:    # a valid datagram with one random byte flipped
                d = bytearray(inject.encode_datagram(int(rng.integers(0, 2**32)), 0, [1.0] * N))
                d[int(rng.integers(0, len(d)))] ^= int(rng.integers(1, 256))
                data = bytes(d)
            else:              # valid
                data = inject.encode_datagram(int(rng.integers(0, 2**32)),
                                              int(rng.integers(0, 2**40)), [2.0] * N)
            p.send(data)
            sent += 1
            if rng.integers(0, 8) == 0:
                p.adc.read(0)
        while p.adc.counters.received < sent:
            before = p.adc.counters.received
            p.adc.read(0)
            if p.adc.counters.received == before:
                break
        c = p.adc.counters
        assert c.received == sent and c.classified() == c.received
        s = p.adc.read(0)
        assert s is None or all(math.isfinite(v) for v in s.values)
    finally:
        p.close()


def test_loss_of_the_stream_is_a_stale_sample_fault_and_a_safe_stop() -> None:
    """Simulated time, real UDP loopback: neutral samples at 1 kHz until 2.5 s, then
    nothing (the values vary: never stuck). The controller reaches READY, then latches
    SENSOR_STALE the instant the last sample is older than stale_sample_s (the intent
    step's watchdog, sample-driven), ramps to zero and sends IDLE to both drives."""
    sched = Scheduler(SimClock())
    adc = inject.InjectAdc(VEHICLE.channels, "127.0.0.1:0", 0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = adc.bound_address
    rig = Rig(VEHICLE, PROFILE, adc, sched)
    stop_s = 2.5
    seq = [0]

    last = [0]

    def sender(now: int) -> None:
        if now < stop_s * NS:
            tx.sendto(inject.encode_datagram(seq[0], now, [5.0 + seq[0] % 7 * 0.1] * N), addr)
            seq[0] += 1
            last[0] = now

    try:
        sched.add_task("inject_sender", 1000, sender, order=10)
        rig.add_tasks()
        sched.run(round(stop_s * NS))
        c = rig.controller
        assert c.state == S.READY and not c.fault_latched, list(c.transitions)
        sched.run(round(3.5 * NS))
        fault = next(tr for tr in c.transitions if tr.dst == S.FAULT)
        assert fault_kind_of(fault.fault) is FaultKind.SENSOR_STALE
        assert fault.t_ns - last[0] == round(VEHICLE.safety.stale_sample_s * NS) + 1
        assert rig.sims is not None
        assert rig.sims.left.axis_state == rig.sims.right.axis_state == 1  # IDLE
        assert adc.counters.accepted == seq[0] and adc.counters.lost == 0
    finally:
        rig.shutdown(sched.clock.now_ns())
        adc.close()
        tx.close()


class TestInjectContract(AdcSourceContract):
    """The seam's contract on the injection port, over a real loopback socket."""

    pytestmark = pytest.mark.wallclock   # a real socket
    CHANNELS = tuple(VEHICLE.channels)
    FIGURE_KEYS = frozenset({"received", "accepted", "bad_size", "bad_magic", "bad_version",
                             "bad_channel_count", "non_finite", "out_of_order", "unauthenticated",
                             "replayed", "lost",
                             "sample_rate_hz"})
    #: three samples 1 µs apart, one of them lost, one a duplicate
    FIGURES_AFTER: ClassVar[Mapping[str, float]] = {"received": 4, "accepted": 3, "out_of_order": 1, "lost": 1,
                     "bad_size": 0, "sample_rate_hz": 1e6}

    def make(self) -> inject.InjectAdc:
        return inject.InjectAdc(self.CHANNELS, "127.0.0.1:0", 0)

    def take_samples(self, src: AdcSource) -> int:
        assert isinstance(src, inject.InjectAdc)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for seq, t_ns in ((0, 1_000), (1, 2_000), (1, 2_000), (3, 3_000)):
                tx.sendto(inject.encode_datagram(seq, t_ns, [float(seq)] * N),
                          src.bound_address)
        return 3_000

    def released(self, src: AdcSource) -> bool:
        """The port is free again: a new socket can bind it."""
        assert isinstance(src, inject.InjectAdc)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(src.bound_address)
            except OSError:
                return False
        return True


@pytest.mark.wallclock  # a real socket
def test_from_options_binds_the_override_else_the_vehicle_files_address() -> None:
    from firmware_bridge.adc import AdcOptions

    clock = SimClock(5_000)
    with inject.InjectAdc.from_options(AdcOptions(VEHICLE, "qolo", clock, "127.0.0.1:0")) as a:
        assert a.address == "127.0.0.1:0" and a.origin == "UDP 127.0.0.1:0"
        assert a.mono_origin_ns == pytest.approx(time.monotonic_ns() - 5_000, abs=NS)
    port = free_udp_port()
    vehicle = VEHICLE.model_copy(update={"adc_driver": VEHICLE.adc_driver.model_copy(update={
        "inject": VEHICLE.adc_driver.inject.model_copy(update={"address": f"127.0.0.1:{port}"})})})
    with inject.InjectAdc.from_options(AdcOptions(vehicle, "qolo", clock)) as b:
        assert b.bound_address == ("127.0.0.1", port)


@pytest.mark.wallclock  # a real socket
def test_a_port_in_use_is_an_address_error() -> None:
    with inject.InjectAdc(VEHICLE.channels, "127.0.0.1:0", 0) as a, \
            pytest.raises(AdcAddressError, match="already in use"):
        inject.InjectAdc(VEHICLE.channels, f"127.0.0.1:{a.bound_address[1]}", 0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
