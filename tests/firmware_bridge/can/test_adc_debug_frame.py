"""The ADC debug frame (``Qolo_AdcDebug``): the DBC, the codec, the publisher, the budget."""

from __future__ import annotations

import math
from pathlib import Path

import can
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.adc import AdcSample
from firmware_bridge.can import adc_debug as ad
from firmware_bridge.can import status as sf
from firmware_bridge.can.busload import drive_traffic, frame_bits, load_fraction
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError

DB = sf.load_status_dbc()
MSG = DB.get_message_by_name("Qolo_AdcDebug")
VEHICLE = load_vehicle("qolo")
#: the second specification: 0.25 mV per count, signed 16 bits, 3 channels per frame
MV_PER_COUNT = 0.25
LIMIT_MV = 32767 * MV_PER_COUNT


def test_dbc_message_matches_the_module() -> None:
    assert (MSG.frame_id, MSG.length) == (ad.ADC_DEBUG_FRAME_ID, ad.ADC_DEBUG_DLC) == (0x7E2, 8)
    assert MSG.is_multiplexed() and MSG.get_signal_by_name("AdcGroup").is_multiplexer
    chans = [s for s in MSG.signals if s.name.startswith("AdcCh")]
    assert len(chans) == ad.MAX_CHANNELS == 24
    for s in chans:
        k = int(s.name[5:])
        assert s.multiplexer_ids == [k // 3] and s.scale == MV_PER_COUNT and s.is_signed
        assert (s.start, s.length) == (8 + 16 * (k % 3), 16)
    assert ad.ADC_DEBUG_FRAME_ID in sf.CONTROLLER_FRAME_IDS


@settings(max_examples=300, deadline=None)
@given(group=st.integers(0, 7), seq=st.integers(0, 31),
       raws=st.lists(st.integers(-32768, 32767), min_size=3, max_size=3))
def test_encoder_is_byte_identical_to_cantools_and_round_trips(
        group: int, seq: int, raws: list[int]) -> None:
    mv = [r * MV_PER_COUNT for r in raws]
    data = ad.encode_adc_debug(group, seq, mv)
    want = MSG.encode({"AdcGroup": group, "AdcSeq": seq,
                       **{f"AdcCh{3 * group + j}": mv[j] for j in range(3)}}, strict=True)
    assert data == want
    back = ad.decode_adc_debug(data)
    assert (back.group, back.seq, list(back.values_mv)) == (group, seq, mv)
    assert list(back.channels()) == [3 * group, 3 * group + 1, 3 * group + 2]


def test_values_outside_the_range_are_clamped_nan_is_zero() -> None:
    back = ad.decode_adc_debug(ad.encode_adc_debug(0, 0, [1e6, -math.inf, math.nan]))
    assert back.values_mv == (LIMIT_MV, -32768 * MV_PER_COUNT, 0.0)
    assert ad.decode_adc_debug(ad.encode_adc_debug(2, 33, [1.0])).values_mv == (1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="8 bytes"):
        ad.decode_adc_debug(b"\0" * 7)


class _Ctl:
    sample: AdcSample | None = None


def test_the_publisher_sends_each_new_sample_once_per_period_with_one_seq() -> None:
    with can.Bus(interface="virtual", channel="adc-debug") as tx, \
            can.Bus(interface="virtual", channel="adc-debug") as rx:
        logged: list[can.Message] = []
        pub = ad.AdcDebugPublisher(tx, 5, log=logged.append)
        ctl = _Ctl()
        values = (10.0, 20.25, 30.5, 4000.0, -1.0, 4999.75, 250.0)
        for k in range(16):
            if k in (0, 9):   # a new sample at tick 0 and tick 9 only
                ctl.sample = AdcSample(k, tuple(v + k for v in values))
            pub.tick(ctl, k * 2_000_000)
        frames = list(iter(lambda: rx.recv(0.05), None))
        # due at ticks 0, 5, 10, 15: tick 5 and 15 have nothing new
        assert len(frames) == pub.tx_frames == 6 and len(logged) == 6
        assert [m.timestamp for m in logged] == [0.0] * 3 + [0.02] * 3
        dec = [DB.decode_message(m.arbitration_id, m.data) for m in frames]
        assert [d["AdcGroup"] for d in dec] == [0, 1, 2, 0, 1, 2]
        assert [d["AdcSeq"] for d in dec] == [0, 0, 0, 1, 1, 1]
        got = [d[f"AdcCh{k}"] for d in dec[3:] for k in range(3 * d["AdcGroup"],
                                                              3 * d["AdcGroup"] + 3)]
        assert got[:7] == [v + 9 for v in values] and got[7:] == [0.0, 0.0]


def test_a_failed_send_is_counted_never_raised() -> None:
    class Broken:
        def send(self, msg: can.Message) -> None:
            raise can.CanOperationError("down")
    pub = ad.AdcDebugPublisher(Broken(), 1)  # type: ignore[arg-type]
    ctl = _Ctl()
    ctl.sample = AdcSample(0, (1.0,) * 7)
    pub.tick(ctl, 0)
    assert (pub.tx_errors, pub.tx_frames) == (3, 0)
    with pytest.raises(ValueError, match="period_ticks"):
        ad.AdcDebugPublisher(Broken(), 0)  # type: ignore[arg-type]


def _vehicle_file(tmp_path: Path, **status: object) -> Path:
    data = yaml.safe_load(Path("firmware_bridge/vehicles/qolo.yaml").read_text())
    data["status"].update(status)
    data["nominal_profile"] = str(Path("firmware_bridge/vehicles/qolo_nominal.yaml").resolve())
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_off_by_default_the_shipped_vehicles_send_none() -> None:
    for name in ("qolo", "qolo_cia402", "qolo_row8", "qolo_vm"):
        v = load_vehicle(name)
        assert v.status.adc_debug_period_ns is None and ad.adc_debug_traffic(v) == []
        assert ad.adc_debug_period_ticks(v) is None


@pytest.mark.parametrize(("period_ns", "budget", "ok"), [
    (100_000_000, 0.40, True), (20_000_000, 0.40, True), (10_000_000, 0.40, False),
    (100_000_000, 0.35, False), (1_000_000_000, 0.35, False)])
def test_the_bus_load_budget_counts_the_debug_frames(
        tmp_path: Path, period_ns: int, budget: float, ok: bool) -> None:
    p = _vehicle_file(tmp_path, adc_debug_period_ns=period_ns, bus_load_max=budget)
    st_ = VEHICLE.status
    base = load_fraction(drive_traffic(VEHICLE), 500_000) + (
        1e9 / st_.period_ns + 1e9 / st_.event_min_gap_ns) * frame_bits(8) / 500_000
    with_debug = base + 3 * 1e9 / period_ns * frame_bits(8) / 500_000   # 7 channels: 3 frames
    assert (with_debug <= budget) == ok
    if ok:
        v = load_vehicle(p)
        assert ad.adc_debug_period_ticks(v) == period_ns * 500 // 1_000_000_000
    else:
        with pytest.raises(ConfigError, match=r"status.adc_debug_period_ns: .*ADC debug frames"):
            load_vehicle(p)


@pytest.mark.parametrize(("period_ns", "why"), [
    (5_000_000, "greater than or equal"), (20_000_000_000, "less than or equal"),
    (21_000_001, "whole number of motion periods")])
def test_a_period_out_of_bounds_or_not_whole_ticks_is_refused(
        tmp_path: Path, period_ns: int, why: str) -> None:
    p = _vehicle_file(tmp_path, adc_debug_period_ns=period_ns, bus_load_max=0.5)
    with pytest.raises(ConfigError, match=f"adc_debug_period_ns.*{why}"):
        load_vehicle(p)


def test_more_channels_than_the_frame_carries_are_refused() -> None:
    v = VEHICLE.model_copy(update={
        "channels": [f"c{k}" for k in range(ad.MAX_CHANNELS + 1)],
        "status": VEHICLE.status.model_copy(update={"adc_debug_period_ns": 100_000_000})})
    with pytest.raises(ConfigError, match="at most 24 channels"):
        sf.check_status_config(v, {}, [], file="v.yaml")
