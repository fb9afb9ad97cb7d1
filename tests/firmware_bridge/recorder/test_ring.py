"""The shared ring between the taps and the writer: records come out whole and in
order across the ring's end, a full ring refuses (the caller drops and counts), and a
record not yet published (or reserved and never counted) is never read."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.recorder import wire
from firmware_bridge.recorder.ring import (
    HEADER_BYTES,
    RingConsumer,
    RingProducer,
    block_bytes,
    ring_bytes,
)

NOTE = wire.NOTE_REC


def shared(size: int) -> memoryview:
    return memoryview(bytearray(HEADER_BYTES + size))


def rec(k: int, pad: int) -> bytes:
    """Record ``k``: a note of ``pad`` bytes of text, ``k`` in its time field."""
    return wire.note(k, "x" * pad)


def put_inline(p: RingProducer, r: bytes) -> bool:
    """The taps' inlined hot path (recorder.py), for one packed record."""
    n, pos = len(r), p.pos
    w = pos[0]
    at = w & p.mask
    if w + n > pos[1] or at > p.size - n:
        at = p.make_room(n)
        if at < 0:
            return False
    p.data[at:at + n] = r
    pos[0] += n
    return True


def times(c: RingConsumer, until: int) -> list[int]:
    return [NOTE.unpack_from(r)[2] for kind, r in c.take(until) if kind == wire.NOTE]


def test_sizes_are_powers_of_two_of_64_bytes_a_record() -> None:
    assert ring_bytes(1024) == 1 << 16 and ring_bytes(1000) == 1 << 16
    assert ring_bytes(1 << 16) == 1 << 22 and block_bytes(1024) == HEADER_BYTES + (1 << 16)
    with pytest.raises(ValueError, match="power of two"):
        RingProducer(bytearray(HEADER_BYTES + 1000))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 120), st.booleans()), min_size=1, max_size=400),
       st.sampled_from([256, 512, 1024]))
def test_every_record_accepted_comes_out_whole_and_in_order(
        steps: list[tuple[int, bool]], size: int) -> None:
    """Records of random lengths (some wider than the rest before the ring's end, some
    leaving fewer bytes than a head there), the consumer taking at random moments:
    what is accepted comes out in order, byte for byte; what is refused is refused only
    when the ring holds no room for it; nothing is lost or read twice."""
    buf = shared(size)
    p, c = RingProducer(buf), RingConsumer(buf)
    accepted: list[bytes] = []
    out: list[bytes] = []
    freed = 0
    for k, (pad, take) in enumerate(steps):
        r = rec(k, pad)
        w = p.pos[0]
        rest = size - (w & (size - 1))
        need = len(r) + (rest if len(r) > rest else 0)  # the rest skipped when too short
        fits = w + need <= freed + size
        assert put_inline(p, r) == fits
        if fits:
            accepted.append(r)
        if take:
            p.publish()
            out += [bytes(x) for _, x in c.take(p.pos[0])]
            c.free()
            freed = c.r
    p.publish()
    out += [bytes(x) for _, x in c.take(p.pos[0])]
    assert out == accepted and c.r == p.pos[0]


def test_a_full_ring_refuses_until_the_consumer_frees_and_wraps_around() -> None:
    buf = shared(256)
    p, c = RingProducer(buf), RingConsumer(buf)
    r = rec(0, 27)  # 40 bytes: six fit in 256
    assert [put_inline(p, rec(k, 27)) for k in range(8)] == [True] * 6 + [False] * 2
    assert p.backlog() == 6
    p.publish()
    assert times(c, p.pos[0]) == list(range(6))
    assert not put_inline(p, r)  # taken, but not yet freed: still no room
    c.free()
    for k in range(6, 12):  # the seventh goes past the end: the rest (16 bytes) skipped
        assert put_inline(p, rec(k, 27))
    p.publish()
    assert p.pos[0] > 256 and times(c, p.pos[0]) == list(range(6, 12))


def test_a_record_not_published_or_not_counted_is_never_read() -> None:
    buf = shared(256)
    p, c = RingProducer(buf), RingConsumer(buf)
    assert put_inline(p, rec(1, 10))
    p.publish()
    assert put_inline(p, rec(2, 10))  # packed and counted, not published: a kill now
    assert times(c, c.published()) == [1]  # the writer reads up to the published index
    # a record packed in place but never counted (an exception between): overwritten
    w = p.pos[0]
    half = rec(3, 10)
    p.data[w & p.mask:(w & p.mask) + 7] = half[:7]  # torn: only a part written
    p.publish()
    assert times(c, c.published()) == [2]
    assert put_inline(p, rec(4, 10))
    p.publish()
    assert times(c, c.published()) == [4]


def test_a_corrupt_length_in_the_ring_is_refused() -> None:
    buf = shared(256)
    p, c = RingProducer(buf), RingConsumer(buf)
    p.data[0:5] = struct.pack("<IB", 3, wire.NOTE)  # shorter than its own head
    p.pos[0] = 40
    p.publish()
    with pytest.raises(ValueError, match="a record of 3 bytes"):
        list(c.take(c.published()))
