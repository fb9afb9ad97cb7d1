"""The byte ring the control thread writes its records into, and the writer reads.

One producer (the control thread's taps) and one consumer (the writer, in a process
of its own) share a block of memory (a ``memfd`` both map; a ``bytearray`` for a
writer on a thread). The block holds two int64 indexes, then ``size_bytes`` of ring
(a power of two): ``W``, the bytes the producer has published since the start, and
``R``, the bytes the consumer has freed. Both only grow; a record's place is its
index modulo the ring's size.

A record is :mod:`.wire`'s (``<IB``: its length, its kind, then its fields) and
never straddles the ring's end: one that would is put at the ring's start, and the
place left before the end is skipped (marked :data:`~.wire.PAD` when it holds a
head; a smaller rest is skipped by both sides without a mark).

The producer packs a record straight into its place (one ``struct.pack_into`` at
an offset it computes; no bytes object, no copy, no lock, no system call), counts
it as reserved, and publishes ``W`` once a tick (:meth:`RingProducer.publish`: one
aligned 8-byte store). A record not published is never read: a program killed
while packing one leaves it unread. When the ring has no room (the consumer
behind), :meth:`RingProducer.make_room` returns -1: the caller drops the record and
counts it; it never waits.

How ``W`` reaches the consumer in order with the bytes before it: the producer's
program also hands its ``W`` over through a pipe every few ticks (the kernel's pipe
lock orders the stores before it, on weakly ordered CPUs too); the consumer reads up
to the last index it received that way (:meth:`RingConsumer.take`), and, once the
pipe has ended (the producer closed it or died: no store is in flight any more),
up to the published ``W``. It frees what it took (``R``) only after its next system
call, so its reads of a record are done before the producer may reuse its place.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from firmware_bridge.recorder import wire

#: the two indexes before the ring (W, R; int64 each, 64 bytes kept for alignment)
HEADER_BYTES = 64
#: the ring's room per ``recorder.queue_records`` record (the motion record's size)
RECORD_BYTES = 64
W, R = 0, 1
#: the ring is written over once at the start, this much at a time (its pages mapped)
PREFAULT_BYTES = 1 << 20
_HEAD = wire.HEAD


def ring_bytes(queue_records: int) -> int:
    """The ring's size for ``queue_records`` records: a power of two, bytes."""
    n = max(queue_records * RECORD_BYTES, 1 << 12)
    return 1 << (n - 1).bit_length()


def block_bytes(queue_records: int) -> int:
    """The shared block's size (indexes and ring), bytes."""
    return HEADER_BYTES + ring_bytes(queue_records)


class RingProducer:
    """The control thread's side of the ring in ``buf`` (from :func:`block_bytes`).

    The hot path is inlined by the taps, on :attr:`pos` (``[W reserved, room until]``,
    bytes since the start) and :attr:`data` (the ring's bytes), for a record of ``n``
    bytes::

        w = pos[0]; at = w & mask
        if w + n > pos[1] or at > size - n:
            at = ring.make_room(n)          # -1: no room, drop the record
        pack_into(data, at, n, ...); pos[0] += n

    and :meth:`publish` once the tick's records are whole. A record packed and not
    yet counted in ``pos[0]`` (an exception in between) is overwritten by the next.
    """

    def __init__(self, buf: Any) -> None:
        view = memoryview(buf)
        self.size = len(view) - HEADER_BYTES
        if self.size <= 0 or self.size & (self.size - 1):
            raise ValueError(f"ring: {self.size} bytes is not a power of two")
        #: the indexes (``index[W] = pos[0]`` publishes, as :meth:`publish`)
        self.index = view[:16].cast("q")
        #: the ring's bytes
        self.data = view[HEADER_BYTES:]
        self.mask = self.size - 1
        #: the bytes reserved since the start (W before it is published), and the
        #: index up to which there is room (the consumer's R as last read plus the size)
        self.pos = [int(self.index[W]), int(self.index[R]) + self.size]
        zeros = bytes(min(self.size, PREFAULT_BYTES))
        for at in range(0, self.size, len(zeros)):  # no page is first touched in the loop
            self.data[at:at + len(zeros)] = zeros

    def make_room(self, n: int) -> int:
        """Where the next ``n``-byte record (more than 0) goes in :attr:`data`: at the
        ring's start when it does not fit before its end (the rest is skipped), or -1:
        no room (the record is to be dropped)."""
        pos = self.pos
        w = pos[0]
        at = w & self.mask
        rest = self.size - at
        skip = rest if n > rest else 0
        if w + skip + n > pos[1]:
            pos[1] = int(self.index[R]) + self.size
            if w + skip + n > pos[1]:
                return -1
        if not skip:
            return at
        if rest >= _HEAD.size:
            _HEAD.pack_into(self.data, at, rest, wire.PAD)
        pos[0] = w + rest
        return 0

    def publish(self) -> None:
        """Make every record reserved so far readable (one aligned 8-byte store)."""
        self.index[W] = self.pos[0]

    def put(self, rec: bytes) -> bool:
        """Copy the packed record ``rec`` in (a note, a transition) and publish it;
        False when there is no room."""
        n = len(rec)
        at = self.make_room(n)
        if at < 0:
            return False
        self.data[at:at + n] = rec
        self.pos[0] += n
        self.publish()
        return True

    def backlog(self) -> int:
        """The records reserved and not yet freed by the consumer (its heads read)."""
        r, end, data, size = int(self.index[R]), self.pos[0], self.data, self.size
        n = 0
        while r < end:
            at = r & self.mask
            if size - at < _HEAD.size:
                r += size - at
                continue
            length, kind = _HEAD.unpack_from(data, at)
            n += kind != wire.PAD
            r += length
        return n


class RingConsumer:
    """The writer's side of the ring in ``buf``."""

    def __init__(self, buf: Any) -> None:
        self.buf = buf
        self.size = len(buf) - HEADER_BYTES
        self.index = memoryview(buf)[:16].cast("q")
        self._mask = self.size - 1
        #: bytes taken (copied out) since the start
        self.r = int(self.index[R])

    def published(self) -> int:
        """The producer's published ``W`` (read it only where no store is in flight:
        after the producer's pipe has ended)."""
        return int(self.index[W])

    def take(self, until: int) -> Iterator[tuple[int, memoryview]]:
        """The records from the last taken up to index ``until`` (``(kind, record)``,
        copied out of the ring), in order; the pads skipped.

        Raises:
            ValueError: the ring holds a record of an impossible length (corrupt).
        """
        r, buf, size = self.r, self.buf, self.size
        while r < until:
            at = r & self._mask
            stop = min(until - r, size - at)  # this lap's part (a rest too short for a
            data = memoryview(bytes(buf[HEADER_BYTES + at:HEADER_BYTES + at + stop]))
            pos = 0  # head is skipped below)
            while stop - pos >= _HEAD.size:
                n, kind = _HEAD.unpack_from(data, pos)
                if n < _HEAD.size or n > stop - pos:
                    raise ValueError(f"recorder ring: a record of {n} bytes at {r + pos}")
                if kind != wire.PAD:
                    yield kind, data[pos:pos + n]
                pos += n
            r += stop
            self.r = r

    def free(self) -> None:
        """Give the producer the room of what was taken (after a system call since)."""
        self.index[R] = self.r


__all__ = ["HEADER_BYTES", "RECORD_BYTES", "R", "RingConsumer", "RingProducer", "W",
           "block_bytes", "ring_bytes"]
