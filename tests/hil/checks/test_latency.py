"""``latency.sample_to_command`` (hil/checks/latency.py): the intent changes found from the
samples by the intent law, and the first command that reflects each, on synthetic tick
tables; a late command fails against the vehicle file's bound, a missing one fails, a
change the controller could not act on (not READY, a fault first) is not judged.

Bounds restated: qolo intent.sample_to_command_s 2.5 ms, a_max 1.5 m/s^2 at 500 Hz."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.states import ControllerState as S
from hil.checks.latency import IntentChange, check_sample_to_command, intent_changes
from hil.record.signals import BASE_COLUMNS, Signals
from hil.riders.contact import RiderModel, load_rider

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
BOUND_S = 0.0025
T_S = 0.002
DV = 1.5 * T_S       # one full deceleration step, m/s


def _samples(pressure: np.ndarray, thumb: np.ndarray | None = None) -> np.ndarray:
    z = np.zeros(pressure.size)
    rider = RiderModel(VEHICLE, load_rider("nominal"), np.random.default_rng(0))
    return np.asarray(rider.channels(z, pressure, z if thumb is None else thumb, z), dtype=float)


def test_intent_changes_are_where_the_law_turns_on_and_off_without_thumbs() -> None:
    t = np.arange(12) / 150
    pressure = np.array([0, 0, 1, 1, 1, 0, 0, 1, 1, 0, 0, 0], dtype=float)
    thumb = np.zeros(12)
    thumb[7:9] = 1.0                      # a thumb pressed: that change is not judged
    got = intent_changes(t, _samples(pressure, thumb), VEHICLE, PROFILE)
    assert got == [IntentChange(t[2], "start"), IntentChange(t[5], "stop"),
                   IntentChange(t[9], "stop")]
    nan = _samples(pressure)
    nan[3, 0] = np.nan                    # a non-finite sample is inactive
    kinds = [(c.kind, round(c.t_s * 150)) for c in intent_changes(t, nan, VEHICLE, PROFILE)]
    assert kinds[:3] == [("start", 2), ("stop", 3), ("start", 4)]


def _table(v: np.ndarray, state: np.ndarray | None = None,
           latched: np.ndarray | None = None) -> Signals:
    n = v.size
    cols = {c: np.zeros(n) for c in BASE_COLUMNS}
    cols.update(t_s=np.arange(n) * T_S, v_cmd_mps=v,
                state=np.full(n, int(S.READY)) if state is None else state,
                fault_latched=np.zeros(n) if latched is None else latched)
    return Signals(columns=cols, adc_channels=())


@pytest.mark.parametrize(("delay_ticks", "ok"), [(1, True), (2, False)])
def test_a_start_is_reflected_by_the_first_non_zero_command(delay_ticks: int, ok: bool) -> None:
    v = np.zeros(20)
    onset_s = 5 * T_S + 0.0004                      # between ticks 5 and 6
    v[5 + delay_ticks:] = DV
    res, fig = check_sample_to_command(_table(v), [IntentChange(onset_s, "start")], VEHICLE)
    lat = (5 + delay_ticks) * T_S - onset_s
    assert res.passed is ok and res.value == pytest.approx(lat) and res.bound == BOUND_S
    assert fig["judged"] == 1 and fig["max_s"] == pytest.approx(lat)


def test_a_stop_is_reflected_by_the_first_full_deceleration_step() -> None:
    v = np.full(30, 1.0)
    v[:5] = np.linspace(0.97, 0.985, 5)            # still accelerating before
    v[5:9] = 1.0
    v[9] = 0.9999                                   # a small noise step is no stop
    v[10:] = 0.9999 - DV * np.arange(1, 21)         # the release, seen at tick 10
    st = np.full(30, int(S.DRIVING))
    changes = [IntentChange(8 * T_S + 1e-4, "stop")]  # between ticks 8 and 9
    res, _ = check_sample_to_command(_table(v, st), changes, VEHICLE)
    assert not res.passed and res.value == pytest.approx(10 * T_S - (8 * T_S + 1e-4))
    changes = [IntentChange(9 * T_S + 1e-4, "stop")]  # between ticks 9 and 10
    res, _ = check_sample_to_command(_table(v, st), changes, VEHICLE)
    assert res.passed and res.value == pytest.approx(10 * T_S - (9 * T_S + 1e-4))
    changes = [IntentChange(11 * T_S + 1e-4, "stop")]  # already decelerating: not judged
    res, fig = check_sample_to_command(_table(v, st), changes, VEHICLE)
    assert res.passed and fig["judged"] == 0


def test_a_stop_seen_through_integer_units_counts_its_first_rounded_step() -> None:
    # CiA 402's rpm on the wire: the controller's full step (3 mm/s) shows as 2 or 3
    # quanta of 1.26 mm/s; with the protocol's rounding (half a quantum at each end) the
    # first falling row reflects the stop, without it only a later, larger step did
    q = 0.00126
    quanta = [893] * 10 + [891, 889, 886, 884, 881, 879, 876, 874, 871, 869]   # release at 10
    quanta += [quanta[-1] - 2 * k - (k + 1) // 2 for k in range(1, 11)]
    v = np.array(quanta, dtype=float) * q      # steps of 2, 2, 3, 2, 3... quanta
    st = np.full(30, int(S.DRIVING))
    changes = [IntentChange(9 * T_S + 1e-4, "stop")]
    assert -np.diff(v[9:12]).max() < DV * (1 - 1e-3)   # the first two steps look short
    res, _ = check_sample_to_command(_table(v, st), changes, VEHICLE, (q / 2, 0.0))
    assert res.passed and res.value == pytest.approx(10 * T_S - (9 * T_S + 1e-4))
    res, _ = check_sample_to_command(_table(v, st), changes, VEHICLE)   # float commands' rule
    assert not res.passed and res.value == pytest.approx(12 * T_S - (9 * T_S + 1e-4))
    # a command that holds its value is no step, whatever the rounding allows
    flat = np.full(30, np.round(1.0 / q) * q)
    res, fig = check_sample_to_command(_table(flat, st), changes, VEHICLE, (DV, 0.0))
    assert fig["changes"][0].get("failed") and not res.passed


def test_changes_the_controller_could_not_act_on_are_not_judged_a_missing_command_fails() -> None:
    v = np.zeros(20)
    st = np.full(20, int(S.READY))
    st[:8] = int(S.WAIT_NEUTRAL)
    latched = np.zeros(20)
    latched[15:] = 1.0
    st[15:] = int(S.FAULT)
    changes = [IntentChange(3 * T_S, "start"),       # WAIT_NEUTRAL: not judged
               IntentChange(10 * T_S, "start")]      # a fault before any command
    res, fig = check_sample_to_command(_table(v, st, latched), changes, VEHICLE)
    assert res.passed and "no intent change to measure" in res.detail
    assert [c["why"] for c in fig["changes"]] == ["not READY at rest",
                                                  "the controller left READY/DRIVING first"]
    res, _ = check_sample_to_command(_table(np.zeros(20)), [IntentChange(10 * T_S, "start")],
                                     VEHICLE)
    assert not res.passed and "no command reflected it" in res.detail
