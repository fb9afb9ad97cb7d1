"""``candump`` as an independent witness of a SocketCAN bus, judged for what it can prove.

A witness can lose frames: under qemu's emulation candump may not be scheduled for
a second while the bus goes on, and its socket's receive queue overflows. So:

* its receive buffer is sized (``candump -r``; as root, in the VM lane, the kernel
  grants it with SO_RCVBUFFORCE and doubles it) and it counts its own drops
  (``candump -d``: SO_RXQ_OVFL; a ``DROPCOUNT: dropped N CAN frames ...`` line
  before the frame whose arrival reported them, i.e. exactly between two witnessed
  frames);
* the capture is bracketed by marker frames (:data:`MARKER_ID`) sent by the test and
  waited for in candump's output (sent again until one shows: a frame sent before
  candump's socket is bound is not its): the start marker proves it listens before
  anything else is sent, the end marker that it has read (or counted as dropped)
  every frame sent before it, so stopping it loses nothing;
* the order is compared per arbitration id (id, extended and remote flags): each
  id has one sender, and the kernel hands one sender's frames to every socket in
  the order sent. The interleaving of two senders' frames may differ between two
  sockets on a multi-CPU machine (each CPU delivers the frames sent from it); the
  lane steers vcan's receive processing to one CPU (RPS) so it does not, and
  :func:`compare` counts such inversions as information, not as a failure;
* a frame of ours the witness does not have is told apart: **reordered** (it is in
  the capture, out of order for its id: a failure), **dropped by the witness**
  (absent, and candump counted at least that many drops: not provable either way,
  reported), or **never on the bus** (absent beyond candump's count: a failure, with
  the device's own drop counters of ``/sys/class/net/<dev>/statistics``).
"""

from __future__ import annotations

import bisect
import io
import itertools
import re
import signal
import subprocess
import time
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import can

#: candump's socket receive buffer asked for (bytes; the kernel doubles it): ~20,000
#: frames at ~800 bytes of kernel memory each, a test's whole traffic
RCVBUF_BYTES = 8 * 1024 * 1024
#: the markers' id: ODrive node 63, command 0x1F. No simulated drive has node 63, and
#: no cangw route of the tests (filters 000:7E0 and 020:7E0) forwards it
MARKER_ID = 0x7FF
#: how long (s) candump has to show a marker (start-up, or catching up at the end)
MARKER_TIMEOUT_S = 120.0
#: a marker is sent again this often (s) until candump shows one
MARKER_RESEND_S = 1.0
DROP_LINE = re.compile(r"^DROPCOUNT: dropped (\d+) CAN frames? on '([^']*)' socket "
                       r"\(total drops (\d+)\)")
#: the kernel's per-device drop counters read before and after (vcan has no others)
DEVICE_COUNTERS = ("rx_dropped", "tx_dropped")

Key = tuple[int, bool, bool, int, bytes]


def key(m: can.Message) -> Key:
    """What identifies a frame on the bus: id, extended and remote flags, DLC, data."""
    return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc,
            b"" if m.is_remote_frame else bytes(m.data))


def sender(k: Key) -> tuple[int, bool, bool]:
    """The part of a key that names one sender: arbitration id and the two flags."""
    return k[0], k[1], k[2]


@dataclass(frozen=True)
class Capture:
    """What candump wrote between the markers: the frames in its order, and its drops
    as (index of the frame before which they happened, how many)."""

    frames: list[can.Message]
    drops: list[tuple[int, int]] = field(default_factory=list)
    device_drops: dict[str, int] = field(default_factory=dict)

    @property
    def dropped(self) -> int:
        """Frames candump's socket counted as dropped (SO_RXQ_OVFL) within the capture."""
        return sum(n for _, n in self.drops)


def parse(text: str) -> tuple[list[can.Message], list[tuple[int, int]]]:
    """Frames and DROPCOUNT reports of candump ``-L -d`` output."""
    frame_lines: list[str] = []
    drops: list[tuple[int, int]] = []
    for line in text.splitlines():
        m = DROP_LINE.match(line)
        if m:
            drops.append((len(frame_lines), int(m.group(1))))
        elif line.strip():
            frame_lines.append(line)
    frames = list(can.CanutilsLogReader(io.StringIO("\n".join(frame_lines) + "\n")))
    return frames, drops


def _is_marker(m: can.Message) -> bool:
    return m.arbitration_id == MARKER_ID and not m.is_extended_id and not m.is_remote_frame


def between_markers(frames: list[can.Message], drops: list[tuple[int, int]], start: bytes,
                    end: bytes) -> tuple[list[can.Message], list[tuple[int, int]]]:
    """The frames between the first start marker (payload beginning with ``start``) and
    the first end marker after it (``end``), markers left out, and the drops reported in
    that span (up to the end marker's arrival, which carries the count of drops just
    before it).

    Raises:
        ValueError: a marker is not in the capture.
    """
    lo = next((i for i, m in enumerate(frames)
               if _is_marker(m) and bytes(m.data).startswith(start)), None)
    hi = None if lo is None else next(
        (i for i in range(lo + 1, len(frames))
         if _is_marker(frames[i]) and bytes(frames[i].data).startswith(end)), None)
    if lo is None or hi is None:
        raise ValueError(f"candump's capture lacks the {'start' if lo is None else 'end'} marker")
    keep = [i for i in range(lo + 1, hi) if not _is_marker(frames[i])]
    # reported with frame i: lost just before it, i.e. before the first kept frame >= i
    span = [(bisect.bisect_left(keep, i), n) for i, n in drops if lo < i <= hi]
    return [frames[i] for i in keep], span


@dataclass(frozen=True)
class Comparison:
    """Our log against the witness (see the module docstring)."""

    ours: int
    reordered: list[tuple[int, can.Message]]   # (index in ours, frame)
    absent: list[tuple[int, can.Message]]
    witness_dropped: int
    inversions: int   # neighbours of ours the other way round in the witness (information)
    device_drops: dict[str, int] = field(default_factory=dict)

    @property
    def never_on_bus(self) -> int:
        """Absent frames beyond what the witness counted as dropped."""
        return max(0, len(self.absent) - self.witness_dropped)

    def verdict(self, what: str) -> str | None:
        """None when every frame of ours is accounted for, else the failure in one line."""
        if self.reordered:
            i, m = self.reordered[0]
            return (f"{what}: {len(self.reordered)} of {self.ours} frames out of order for "
                    f"their id in candump's capture, the first frame {i} (id "
                    f"0x{m.arbitration_id:X}, data {bytes(m.data).hex()})")
        if self.never_on_bus:
            i, m = self.absent[0]
            return (f"{what}: {len(self.absent)} of {self.ours} frames not in candump's capture "
                    f"and candump counted only {self.witness_dropped} dropped: the bench "
                    f"logged frames that never reached the bus (the first: frame {i}, id "
                    f"0x{m.arbitration_id:X}, data {bytes(m.data).hex()}; the device's drop "
                    f"counters meanwhile: {self.device_drops})")
        return None

    def note(self, what: str) -> str | None:
        """What the witness could not prove (its own drops), or None."""
        if not self.absent:
            return None
        return (f"{what}: {len(self.absent)} of {self.ours} frames not witnessed, all within "
                f"the {self.witness_dropped} frames candump counted as dropped (DROPCOUNT)")


def compare(ours: Sequence[can.Message], witness: Capture) -> Comparison:
    """Each sender's frames of ``ours`` against the same sender's frames in the capture,
    in order (a greedy subsequence that skips a frame it cannot place); a skipped frame
    is *reordered* if the capture has an unplaced frame with its key, else *absent*."""
    w_by: dict[tuple[int, bool, bool], list[Key]] = defaultdict(list)
    for m in witness.frames:
        k = key(m)
        w_by[sender(k)].append(k)
    o_by: dict[tuple[int, bool, bool], list[tuple[int, can.Message]]] = defaultdict(list)
    for i, m in enumerate(ours):
        o_by[sender(key(m))].append((i, m))
    reordered: list[tuple[int, can.Message]] = []
    absent: list[tuple[int, can.Message]] = []
    for s, frames in o_by.items():
        seq = w_by.get(s, [])
        used = [False] * len(seq)
        skipped: list[tuple[int, can.Message]] = []
        j = 0
        for i, m in frames:
            k = key(m)
            at = next((x for x in range(j, len(seq)) if seq[x] == k), None)
            if at is None:
                skipped.append((i, m))
                continue
            used[at] = True
            j = at + 1
        spare = Counter(seq[x] for x in range(len(seq)) if not used[x])
        for i, m in skipped:
            k = key(m)
            if spare[k]:
                spare[k] -= 1
                reordered.append((i, m))
            else:
                absent.append((i, m))
    return Comparison(len(ours), sorted(reordered, key=lambda x: x[0]),
                      sorted(absent, key=lambda x: x[0]), witness.dropped,
                      _inversions(ours, witness.frames), dict(witness.device_drops))


def _inversions(ours: Sequence[can.Message], witness: Sequence[can.Message]) -> int:
    """Neighbours among the frames of ours that occur once in each log, which the witness
    has in the other order: how much the interleaving differs between the two sockets."""
    in_w = Counter(key(m) for m in witness)
    in_o = Counter(key(m) for m in ours)
    pos = {k: n for n, m in enumerate(witness) if in_w[k := key(m)] == 1}
    order = [pos[k] for m in ours if (k := key(m)) in pos and in_o[k] == 1]
    return sum(a > b for a, b in itertools.pairwise(order))


def device_counters(channel: str) -> dict[str, int]:
    """The kernel's drop counters of the network device ``channel`` (0 where absent)."""
    out = {}
    for name in DEVICE_COUNTERS:
        f = Path("/sys/class/net") / channel / "statistics" / name
        try:
            out[name] = int(f.read_text())
        except (OSError, ValueError):
            out[name] = 0
    return out


class Candump:
    """``candump -L -d -r RCVBUF channel`` writing to ``path``, bracketed by markers.

    Raises (constructor): AssertionError when candump exits at once or never shows the
    start marker within :data:`MARKER_TIMEOUT_S`."""

    def __init__(self, channel: str, path: Path, rcvbuf_bytes: int = RCVBUF_BYTES) -> None:
        self.channel, self.path = channel, path
        self.err_path = path.with_suffix(".stderr")
        self._f = path.open("w")
        self._err = self.err_path.open("w")
        self.p = subprocess.Popen(["candump", "-L", "-d", "-r", str(rcvbuf_bytes), channel],
                                  stdout=self._f, stderr=self._err)
        self._bus = can.Bus(interface="socketcan", channel=channel, can_filters=[
            {"can_id": MARKER_ID, "can_mask": 0x7FF, "extended": False}])
        self._seen = 0   # characters of the capture already searched for a marker
        self.devices_before = device_counters(channel)
        self._mark(b"start")

    def _mark(self, tag: bytes) -> None:
        """Send marker frames (payload ``tag`` and a count) until candump has written one:
        until then its socket may not be bound yet, and a frame sent is not its."""
        needle = f"{MARKER_ID:03X}#{tag.hex().upper()}"
        end = time.monotonic() + MARKER_TIMEOUT_S
        n, next_send = 0, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= next_send:
                self._bus.send(can.Message(arbitration_id=MARKER_ID, is_extended_id=False,
                                           data=tag + bytes([n % 256])))
                n, next_send = n + 1, time.monotonic() + MARKER_RESEND_S
            text = self.path.read_text()
            if needle in text[self._seen:]:
                self._seen = text.index(needle, self._seen) + len(needle)
                return
            assert self.p.poll() is None, (f"candump exited ({self.p.returncode}): "
                                           f"{self.err_path.read_text()[-500:]}")
            time.sleep(0.05)
        raise AssertionError(f"candump did not show a {tag!r} marker within "
                             f"{MARKER_TIMEOUT_S:g} s ({n} sent)")

    def stop(self) -> Capture:
        """The end marker, then stop candump (SIGINT) and read what it wrote between the
        markers."""
        try:
            self._mark(b"end")
        finally:
            self.close()
        after = device_counters(self.channel)
        frames, drops = between_markers(*parse(self.path.read_text()), b"start", b"end")
        return Capture(frames, drops, {k: after[k] - self.devices_before[k] for k in after})

    def close(self) -> None:
        """Stop candump (SIGINT, which flushes its output; SIGKILL after 10 s) and close
        the marker bus. Safe twice."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(10)
        for f in (self._f, self._err):
            f.close()
        self._bus.shutdown()

    def stderr(self) -> str:
        """candump's stderr (it warns there when the buffer asked for was not granted)."""
        return self.err_path.read_text() if self.err_path.exists() else ""


__all__ = ["MARKER_ID", "RCVBUF_BYTES", "Candump", "Capture", "Comparison", "between_markers",
           "compare", "device_counters", "key", "parse"]
