"""The guided calibration's prompt frame on the bus (``qolo_controller.dbc``, ``Qolo_Prompt``).

One classic frame, id 0x7E1, DLC 4, little-endian signals, sent by
``qolo-controller calibrate`` on each change of step and every status period while a
session runs: the step (:class:`CalStep`), the sweep segment (1..10) and the posture
asked for, the time left in the step and, at the end, why the session ended
(:class:`CalResult`). A display, the bench's rider (``hil.riders.prompted``) or any
CAN tool with the DBC reads it. The drives are IDLE during a session (no command
frames): this frame adds far less than the command traffic it replaces, so the
bus plan (``status.bus_load_max``) is the driving one.

Bit layout (start bit | length, Intel order): CalStep 0|4, CalSegment 4|4,
CalPosture 8|4, CalRemaining 16|8 (0.1 s), CalResult 24|8. Plain ``struct``; a
test proves it byte-identical to cantools.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

from firmware_bridge.can.frame import Frame
from firmware_bridge.can.status import PROMPT_FRAME_ID

PROMPT_DLC = 4
PROMPT_MESSAGE = "Qolo_Prompt"
REMAINING_SCALE_S = 0.1
NO_POSTURE = 15
_U32 = struct.Struct("<I")


class CalStep(IntEnum):
    """A calibration session's steps, in order (then DONE or FAILED)."""

    NONE = 0
    WAIT_DRIVES = 1
    STAND_RELAXED = 2
    NEUTRAL = 3
    SWEEP = 4
    COMPUTING = 5
    DONE = 6
    FAILED = 7


class CalResult(IntEnum):
    """Why a session ended (OK while it runs, or when the profile was written)."""

    OK = 0
    INTERRUPTED = 1
    STEPPED_OFF = 2
    FAULT = 3
    INVALID = 4
    START_TIMEOUT = 5
    WRITE_FAILED = 6


@dataclass(frozen=True, slots=True)
class Prompt:
    """The content of one prompt frame (``posture``: index into
    :data:`firmware_bridge.calibration.POSTURES`, or :data:`NO_POSTURE`)."""

    step: CalStep
    segment: int = 0
    posture: int = NO_POSTURE
    remaining_s: float = 0.0
    result: CalResult = CalResult.OK


def encode_prompt(p: Prompt) -> bytes:
    """The 4 payload bytes (remaining time clamped to 0..25.5 s)."""
    rem = min(255, max(0, round(p.remaining_s / REMAINING_SCALE_S)))
    word = (int(p.step) & 0xF | (p.segment & 0xF) << 4 | (p.posture & 0xF) << 8
            | rem << 16 | (int(p.result) & 0xFF) << 24)
    return _U32.pack(word)


def decode_prompt(data: bytes | bytearray) -> Prompt:
    """The inverse of :func:`encode_prompt`.

    Raises:
        ValueError: not 4 bytes, or a step or result code this version does not know.
    """
    if len(data) != PROMPT_DLC:
        raise ValueError(f"prompt frame needs {PROMPT_DLC} bytes, got {len(data)}")
    (w,) = _U32.unpack(bytes(data))
    return Prompt(CalStep(w & 0xF), w >> 4 & 0xF, w >> 8 & 0xF,
                  (w >> 16 & 0xFF) * REMAINING_SCALE_S, CalResult(w >> 24 & 0xFF))


def build_prompt_frame(p: Prompt, t_ns: int) -> Frame:
    """The prompt frame (timestamp = run time ``t_ns / 1e9`` s); no I/O."""
    return Frame(arbitration_id=PROMPT_FRAME_ID, is_extended_id=False, is_rx=False,
                 data=encode_prompt(p), timestamp=t_ns / 1e9)


__all__ = ["NO_POSTURE", "PROMPT_DLC", "PROMPT_FRAME_ID", "PROMPT_MESSAGE", "CalResult",
           "CalStep", "Prompt", "build_prompt_frame", "decode_prompt", "encode_prompt"]
