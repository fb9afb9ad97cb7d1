"""The records the control thread hands the writer: raw ``struct``-packed bytes.

A record is ``<IB`` (its whole length in bytes, its kind) then its fields; the taps
pack them into the shared ring (:mod:`.ring`: one ``pack_into`` each, no object
crosses to the writer) and the writer (:mod:`.writer`, in a process of its own)
unpacks them.
Strings (a transition's reason, a note) are UTF-8, each after its ``<I`` length.
"""

from __future__ import annotations

import struct
from typing import Any

INTENT, MOTION, TX, RX, TRANSITION, NOTE = range(6)
#: the place left at the ring's end before a record put at its start (:mod:`.ring`)
PAD = 255

HEAD = struct.Struct("<IB")
#: t_ns, pressure, cop, v_ref, omega_ref, thumb left, thumb right, active, neutral,
#: gate open, new sample; a new sample follows as ``<qI`` (its t_ns, n) and n float64
INTENT_REC = struct.Struct("<IBq6d????")
SAMPLE_HEAD = struct.Struct("<qI")
#: t_ns, state, v, omega, left, right, left measured, right measured, frames l, frames r
MOTION_REC = struct.Struct("<IBqB6dBB")
#: timestamp (run time, s), id, rtr, extended, error, dlc; then the data bytes
FRAME_REC = struct.Struct("<IBdI???B")
#: a frame of up to 8 data bytes in one fixed layout (the data zero-padded to 8)
FRAME8_REC = struct.Struct("<IBdI???B8s")
#: t_ns, fault code; then seven strings (src, dst, reason, fault kind, subject, detail)
TRANSITION_REC = struct.Struct("<IBqB")
#: t_ns; then the text
NOTE_REC = struct.Struct("<IBq")
_LEN = struct.Struct("<I")


def pack_strings(*texts: str) -> bytes:
    """Each text as ``<I`` length and UTF-8 bytes."""
    out = bytearray()
    for t in texts:
        raw = t.encode("utf-8", "replace")
        out += _LEN.pack(len(raw))
        out += raw
    return bytes(out)


def unpack_strings(data: bytes | memoryview, at: int, n: int) -> list[str]:
    """``n`` strings packed by :func:`pack_strings` from offset ``at``."""
    out = []
    for _ in range(n):
        (size,) = _LEN.unpack_from(data, at)
        at += 4
        out.append(bytes(data[at:at + size]).decode("utf-8", "replace"))
        at += size
    return out


def frame(t_s: float, can_id: int, rtr: bool, ext: bool, err: bool, data: bytes,
          rx: bool) -> bytes:
    """A sent (``rx`` False) or received frame record."""
    return FRAME_REC.pack(FRAME_REC.size + len(data), RX if rx else TX, t_s, can_id, rtr,
                          ext, err, len(data)) + data


def transition(tr: Any) -> bytes:
    """A :class:`~firmware_bridge.transitions.Transition` record."""
    f = tr.fault
    tail = pack_strings(tr.src.name, tr.dst.name, tr.reason,
                        "" if f is None else f.kind.name, "" if f is None else f.subject,
                        "" if f is None else f.detail)
    return TRANSITION_REC.pack(TRANSITION_REC.size + len(tail), TRANSITION, tr.t_ns,
                               0 if f is None else int(f.kind)) + tail


def note(t_ns: int, text: str) -> bytes:
    """A ``/qolo/log`` line record."""
    raw = text.encode("utf-8", "replace")
    return NOTE_REC.pack(NOTE_REC.size + len(raw), NOTE, t_ns) + raw


__all__ = ["FRAME8_REC", "FRAME_REC", "HEAD", "INTENT", "INTENT_REC", "MOTION", "MOTION_REC", "NOTE",
           "NOTE_REC", "PAD", "RX", "SAMPLE_HEAD", "TRANSITION", "TRANSITION_REC", "TX", "frame",
           "note", "pack_strings", "transition", "unpack_strings"]
