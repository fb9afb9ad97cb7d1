"""Scenario expectations: the models (check: discriminator) and their evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import TypeAdapter, ValidationError

from firmware_bridge.states import ControllerState as S
from hil.checks.expectations import evaluate
from hil.record.signals import BASE_COLUMNS, Signals
from hil.scenario.expect import (
    AlwaysExpect,
    BoundsExpect,
    Expectation,
    NeverExpect,
    StateAtExpect,
    expectation_signals,
)

T = 0.002
TA = TypeAdapter(list[Expectation])


def sig() -> Signals:
    """v ramps 0 → 1 m/s over 0..1 s, holds to 3 s; DRIVING from 0.5 s."""
    t = np.arange(1501) * T
    cols: dict[str, np.ndarray] = {c: np.zeros(t.size) for c in BASE_COLUMNS}
    cols["t_s"] = t
    cols["v_cmd_mps"] = np.clip(t, 0.0, 1.0)
    cols["state"] = np.where(t < 0.5, float(S.READY), float(S.DRIVING))
    return Signals(columns=cols, adc_channels=())


def ev(*entries: dict[str, object]) -> list[tuple[str, str]]:
    return [(r.verdict, r.detail) for r in evaluate(TA.validate_python(list(entries)), sig())]


def test_models_discriminate_on_check() -> None:
    es = TA.validate_python(
        [
            {"name": "a", "check": "bounds", "signal": "v_cmd_mps", "max": 1.5},
            {"name": "b", "check": "state_at", "t_s": 1.0, "state": "driving"},
            {"name": "c", "check": "reaches", "signal": "v_cmd_mps", "value": 1, "within_s": 2},
            {"name": "d", "check": "never", "signal": "v_cmd_mps", "op": "<", "value": 0},
            {"name": "e", "check": "always", "signal": "v_cmd_mps", "op": ">=", "value": 0},
        ]
    )
    assert [type(e).__name__ for e in es] == [
        "BoundsExpect",
        "StateAtExpect",
        "ReachesExpect",
        "NeverExpect",
        "AlwaysExpect",
    ]
    assert isinstance(es[1], StateAtExpect) and es[1].state == "DRIVING"
    assert expectation_signals(es[1]) == ("state",) and expectation_signals(es[0]) == ("v_cmd_mps",)


@pytest.mark.parametrize(
    "bad",
    [
        {"name": "a", "check": "bounds", "signal": "v_cmd_mps"},  # no bound
        {"name": "a", "check": "bounds", "signal": "v", "min": 2, "max": 1},
        {"name": "a", "check": "bounds", "signal": "v", "max": 1, "extra": 1},  # extra="forbid"
        {"name": "a", "check": "bounds", "signal": "v", "max": 1, "from_s": 2, "until_s": 1},
        {"name": "a", "check": "state_at", "t_s": 1, "state": "FLYING"},
        {"name": "a", "check": "never", "signal": "v", "op": "=~", "value": 0},
        {"name": "a", "check": "reaches", "signal": "v", "value": 1, "within_s": 0},
        {"name": "a", "check": "sometimes", "signal": "v"},
        {"check": "bounds", "signal": "v", "max": 1},  # no name
    ],
)
def test_bad_entries_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        TA.validate_python([bad])


def test_bounds() -> None:
    (ok, _), (bad, detail), (win, _) = ev(
        {"name": "a", "check": "bounds", "signal": "v_cmd_mps", "min": 0, "max": 1.0},
        {"name": "b", "check": "bounds", "signal": "v_cmd_mps", "max": 0.5},
        {"name": "c", "check": "bounds", "signal": "v_cmd_mps", "max": 0.5, "until_s": 0.5},
    )
    assert (ok, bad, win) == ("pass", "fail", "pass")
    assert "at t = 1 s (worst; first at t = 0.502 s" in detail


def test_state_at_reaches_never_always() -> None:
    res = ev(
        {"name": "s1", "check": "state_at", "t_s": 0.4, "state": "READY"},
        {"name": "s2", "check": "state_at", "t_s": 0.4, "state": "DRIVING"},
        {
            "name": "r1",
            "check": "reaches",
            "signal": "v_cmd_mps",
            "value": 1.0,
            "tolerance": 0.01,
            "within_s": 1.0,
        },
        {
            "name": "r2",
            "check": "reaches",
            "signal": "v_cmd_mps",
            "value": 1.0,
            "within_s": 0.5,
            "from_s": 0.2,
        },
        {"name": "n1", "check": "never", "signal": "v_cmd_mps", "op": ">", "value": 1.0},
        {"name": "n2", "check": "never", "signal": "v_cmd_mps", "op": ">=", "value": 0.9},
        {
            "name": "a1",
            "check": "always",
            "signal": "v_cmd_mps",
            "op": ">=",
            "value": 0.5,
            "from_s": 0.5,
        },
        {"name": "a2", "check": "always", "signal": "v_cmd_mps", "op": "==", "value": 1.0},
    )
    assert [v for v, _ in res] == ["pass", "fail", "pass", "fail", "pass", "fail", "pass", "fail"]
    assert "at t = 0.992 s" in res[2][1]
    assert "closest 0.7 at t = 0.7 s" in res[3][1]
    assert "at t = 0.9 s" in res[5][1]


@given(late_ms=st.integers(min_value=1, max_value=20))
def test_a_deadline_observed_on_a_bus_allows_the_delivery_tolerance_and_no_more(
        late_ms: int) -> None:
    # v first reaches 1.0 at t = 1.0 s; a deadline of 0.5 s from 0.5 - late s misses it by
    # late; the table observed on a bus (process mode) may show it up to late_s later
    miss_s = late_ms * T
    (e,) = TA.validate_python([{"name": "r", "check": "reaches", "signal": "v_cmd_mps",
                                "value": 1.0, "within_s": 0.5, "from_s": 0.5 - miss_s}])
    exact = evaluate([e], sig())[0]
    assert exact.verdict == "fail" and "tolerance" not in exact.detail
    ok = evaluate([e], sig(), late_s=miss_s + T / 2)[0]
    assert ok.verdict == "pass" and "delivery tolerance" in ok.detail, ok.detail
    short = evaluate([e], sig(), late_s=miss_s - T / 2)[0]
    assert short.verdict == "fail" and "delivery tolerance" in short.detail, short.detail
    # the other kinds are not moved by it
    (b,) = TA.validate_python([{"name": "b", "check": "bounds", "signal": "v_cmd_mps",
                                "max": 0.5, "until_s": 0.5 + miss_s}])
    assert evaluate([b], sig(), late_s=1.0)[0].verdict == "fail"


def test_names_and_evidence() -> None:
    es = TA.validate_python(
        [{"name": "slow", "check": "bounds", "signal": "v_cmd_mps", "max": 0.5}]
    )
    (r,) = evaluate(es, sig())
    assert r.name == "expect:slow" and r.bound == 0.5 and r.value == pytest.approx(1.0)


def test_missing_signal_is_a_clear_fail() -> None:
    es: list[Expectation] = [
        BoundsExpect(name="x", check="bounds", signal="adc_nope", max=1.0),
        NeverExpect(name="y", check="never", signal="v_cmd_mps", op="<", value=0.0),
    ]
    r = evaluate(es, sig())
    assert r[0].verdict == "fail" and "'adc_nope' is not in the recorded table" in r[0].detail
    assert r[1].verdict == "pass"


def test_empty_window_fails() -> None:
    (r,) = ev({"name": "late", "check": "bounds", "signal": "v_cmd_mps", "max": 2, "from_s": 10.0})
    assert r[0] == "fail" and "no rows" in r[1]


@given(thr=st.floats(-0.5, 1.5), op=st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
def test_never_and_always_are_complements(thr: float, op: str) -> None:
    never = NeverExpect(name="n", check="never", signal="v_cmd_mps", op=op, value=thr)  # type: ignore[arg-type]
    always = AlwaysExpect(name="a", check="always", signal="v_cmd_mps", op=op, value=thr)  # type: ignore[arg-type]
    rn, ra = evaluate([never, always], sig())
    x = sig()["v_cmd_mps"]
    holds = {
        "<": x < thr,
        "<=": x <= thr,
        ">": x > thr,
        ">=": x >= thr,
        "==": x == thr,
        "!=": x != thr,
    }[op]
    assert rn.passed == (not holds.any())
    assert ra.passed == bool(holds.all())
