"""The candump witness's judgement (``tests/support/candump.py``), on captures written here
in candump's ``-L -d`` format: runs everywhere (the VM lane runs candump itself).

Every frame of ours is in the capture, in order per sender; frames the capture has
and we do not are fine; a frame of ours missing is *dropped by the witness* only up to
the number candump counted, else it *never reached the bus*; a frame present but out
of order for its id is a failure; two senders interleaved differently is not."""

from __future__ import annotations

import can
import pytest

from tests.support.candump import (
    MARKER_ID,
    Capture,
    between_markers,
    compare,
    parse,
)


def frame(arb: int, data: bytes = b"", *, rtr: bool = False, dlc: int | None = None
          ) -> can.Message:
    return can.Message(arbitration_id=arb, is_extended_id=False, is_remote_frame=rtr,
                       data=None if rtr else data, dlc=dlc if dlc is not None else len(data))


def line(m: can.Message, t: float = 1.0) -> str:
    body = f"R{m.dlc}" if m.is_remote_frame else bytes(m.data).hex().upper()
    return f"({t:.6f}) vcan0 {m.arbitration_id:03X}#{body}"


def drop_line(n: int, total: int) -> str:
    return (f"DROPCOUNT: dropped {n} CAN frame{'s' if n > 1 else ''} on 'vcan0' socket "
            f"(total drops {total})")


def capture(frames: list[can.Message], drops: list[tuple[int, int]] | None = None) -> Capture:
    return Capture(frames, drops or [])


A = [frame(0x001, bytes([i, 0, 0, 0, 8, 0, 0, 0])) for i in range(6)]   # heartbeats, node 0
B = [frame(0x00D, bytes([0, 0, 0, i, 0, 0, 0, 0])) for i in range(6)]   # vel commands, node 0


def interleave(*runs: list[can.Message]) -> list[can.Message]:
    return [m for group in zip(*runs, strict=True) for m in group]


def test_parse_reads_frames_and_places_each_drop_report() -> None:
    rtr = frame(0x009, rtr=True, dlc=8)
    text = "\n".join([line(A[0]), drop_line(2, 2), line(A[1]), line(rtr), drop_line(1, 3),
                      line(B[0]), ""])
    frames, drops = parse(text)
    assert [m.arbitration_id for m in frames] == [0x001, 0x001, 0x009, 0x00D]
    assert frames[2].is_remote_frame and frames[2].dlc == 8
    assert bytes(frames[3].data) == bytes(B[0].data)
    # a report comes with the frame after the drops: 2 lost before frames[1], 1 before [3]
    assert drops == [(1, 2), (3, 1)]


def test_between_markers_keeps_the_span_and_the_drops_reported_by_the_end_marker() -> None:
    start = [frame(MARKER_ID, b"start" + bytes([n])) for n in range(2)]   # sent until seen
    end = frame(MARKER_ID, b"end\x00")
    text = "\n".join([line(B[5]), drop_line(4, 4), line(start[0]), line(A[0]), line(start[1]),
                      line(A[1]), drop_line(3, 7), line(end), line(B[4])])
    frames, drops = between_markers(*parse(text), b"start", b"end")
    assert [bytes(m.data) for m in frames] == [bytes(A[0].data), bytes(A[1].data)]
    assert drops == [(2, 3)]   # the 4 before the start marker are not the capture's
    with pytest.raises(ValueError, match="end marker"):
        between_markers(*parse(line(start[0])), b"start", b"end")
    with pytest.raises(ValueError, match="start marker"):
        between_markers(*parse(line(end)), b"start", b"end")


def test_every_frame_witnessed_in_order_per_sender_passes() -> None:
    ours = interleave(A, B)
    extra = frame(0x021, bytes(8))   # another node's traffic: only the witness has it
    witness = [extra, *ours[:5], extra, *ours[5:]]
    c = compare(ours, capture(witness))
    assert c.verdict("t") is None and c.note("t") is None
    assert c.inversions == 0


def test_another_interleaving_of_two_senders_is_information_not_a_failure() -> None:
    ours = interleave(A, B)
    witness = list(ours)
    witness[2], witness[3] = witness[3], witness[2]   # A[1] and B[1] swapped: two senders
    c = compare(ours, capture(witness))
    assert c.verdict("t") is None
    assert c.inversions == 1


def test_a_frame_out_of_order_for_its_id_fails_as_reordered() -> None:
    ours = list(A)
    witness = [A[0], A[2], A[1], *A[3:]]
    c = compare(ours, capture(witness))
    assert len(c.reordered) == 1 and not c.absent
    assert "out of order for their id" in (c.verdict("t") or "")


@pytest.mark.parametrize("counted", [0, 1])
def test_a_missing_frame_is_a_witness_drop_only_if_counted(counted: int) -> None:
    ours = interleave(A, B)
    witness = [m for m in ours if m is not B[3]]
    drops = [(6, counted)] if counted else []
    c = compare(ours, capture(witness, drops))
    assert [i for i, _ in c.absent] == [7] and not c.reordered
    if counted:
        assert c.verdict("t") is None
        assert "within the 1 frames candump counted as dropped" in (c.note("t") or "")
    else:
        verdict = c.verdict("t") or ""
        assert "never reached the bus" in verdict and "frame 7, id 0xD" in verdict


def test_more_missing_than_counted_fails() -> None:
    ours = list(A)
    c = compare(ours, capture([A[0], A[3], A[5]], [(1, 1)]))
    assert len(c.absent) == 3 and c.never_on_bus == 2
    assert "never reached the bus" in (c.verdict("t") or "")


def test_a_changed_byte_or_id_is_absent() -> None:
    ours = list(B)
    changed = [*B[:2], frame(0x00D, bytes([0, 0, 0, 2, 0, 0, 0, 1])), *B[3:]]
    assert [i for i, _ in compare(ours, capture(changed)).absent] == [2]
    moved = [*B[:2], frame(0x02D, bytes(B[2].data)), *B[3:]]
    assert [i for i, _ in compare(ours, capture(moved)).absent] == [2]


def test_one_of_identical_frames_dropped_is_absent_not_reordered() -> None:
    same = [frame(0x001, bytes([0, 0, 0, 0, 8, 0, 0, 0]))] * 4
    c = compare(same, capture(same[:3], [(2, 1)]))
    assert len(c.absent) == 1 and not c.reordered and c.verdict("t") is None
