"""The calibration prompt frame: the struct codec byte-identical to cantools with the DBC,
over every step, segment, posture, result and a sweep of remaining times."""

from __future__ import annotations

import itertools

import pytest

from firmware_bridge.calibration import POSTURES
from firmware_bridge.can import prompt as pf
from firmware_bridge.can.status import load_status_dbc

DB = load_status_dbc()
MSG = DB.get_message_by_name(pf.PROMPT_MESSAGE)


def test_dbc_message_matches_the_module() -> None:
    assert (MSG.frame_id, MSG.length, MSG.is_extended_frame) == (pf.PROMPT_FRAME_ID,
                                                                 pf.PROMPT_DLC, False)
    steps = MSG.get_signal_by_name("CalStep").choices
    assert {int(k): str(v) for k, v in steps.items()} == {int(s): s.name for s in pf.CalStep}
    results = MSG.get_signal_by_name("CalResult").choices
    assert {int(k): str(v) for k, v in results.items()} == {int(r): r.name
                                                           for r in pf.CalResult}
    postures = MSG.get_signal_by_name("CalPosture").choices
    assert {int(k): str(v) for k, v in postures.items()} == {
        **{i: p.upper().replace("-", "_") for i, p in enumerate(POSTURES)}, 15: "NONE"}
    assert MSG.get_signal_by_name("CalRemaining").scale == pf.REMAINING_SCALE_S


@pytest.mark.parametrize(("step", "result"), list(itertools.product(pf.CalStep, pf.CalResult)))
def test_codec_equals_cantools(step: pf.CalStep, result: pf.CalResult) -> None:
    for segment, posture, rem in itertools.product(range(11), (*range(5), 15),
                                                   (0.0, 0.1, 1.7, 25.5)):
        p = pf.Prompt(step, segment, posture, rem, result)
        want = MSG.encode({"CalStep": int(step), "CalSegment": segment, "CalPosture": posture,
                           "CalRemaining": rem, "CalResult": int(result)}, strict=True)
        got = pf.encode_prompt(p)
        assert got == want
        back = pf.decode_prompt(got)
        assert back.remaining_s == pytest.approx(rem) and back.step is step
        assert (back.segment, back.posture, back.result) == (segment, posture, result)


def test_remaining_time_is_clamped() -> None:
    assert pf.decode_prompt(pf.encode_prompt(pf.Prompt(pf.CalStep.NEUTRAL,
                                                       remaining_s=99.0))).remaining_s == 25.5
    with pytest.raises(ValueError, match="4 bytes"):
        pf.decode_prompt(b"\x00")
