"""ReplayAdc: newest sample at or before now, stale injection, cursor, validation; the
seam's contract (tests/support/adc_contract.py) on ReplayAdc and BlockReplayAdc."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from firmware_bridge.adc import AdcSample, AdcSource
from hil.scenario.replay_adc import BlockReplayAdc, ReplayAdc, sample_times_ns
from tests.support.adc_contract import AdcSourceContract

CH = ("a", "b", "c")


def make(n: int = 10, frozen: np.ndarray | None = None) -> ReplayAdc:
    t = np.arange(n, dtype=np.int64) * 1_000_000 + 500  # 1 kHz, first at 500 ns
    vals = np.arange(n * 3, dtype=float).reshape(n, 3)
    return ReplayAdc(CH, t, vals, frozen)


def test_is_an_adc_source_with_channels() -> None:
    adc = make()
    assert isinstance(adc, AdcSource) and adc.channels == CH and len(adc) == 10


def test_newest_sample_at_or_before_now() -> None:
    adc = make()
    assert adc.read(0) is None and adc.read(499) is None
    s = adc.read(500)
    assert s == AdcSample(500, (0.0, 1.0, 2.0))
    assert adc.read(1_000_499).t_ns == 500
    s = adc.read(1_000_500)
    assert s.t_ns == 1_000_500 and s.values == (3.0, 4.0, 5.0)
    assert all(type(v) is float for v in s.values)
    assert adc.read(10**12).t_ns == 9_000_500  # past the end: the last sample
    assert adc.read(2_500_000).t_ns == 2_000_500  # going back in time still works


def test_forward_jumps_of_any_size_match_bisect() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.integers(1, 5000, size=5000)).astype(np.int64)
    vals = rng.normal(size=(5000, 3))
    adc = ReplayAdc(CH, t, vals)
    now = 0
    for _ in range(2000):
        now += int(rng.integers(0, 40_000))
        i = int(np.searchsorted(t, now, side="right")) - 1
        s = adc.read(now)
        if i < 0:
            assert s is None
        else:
            assert s.t_ns == t[i] and s.values == tuple(vals[i])


def test_frozen_keeps_last_sample_with_its_old_time() -> None:
    frozen = np.zeros(10, dtype=bool)
    frozen[3:7] = True
    adc = make(frozen=frozen)
    before = adc.read(2_000_500)
    for now in (3_000_500, 4_000_000, 6_999_999):
        s = adc.read(now)
        assert s is before and s.t_ns == 2_000_500  # age grows: stale
    assert adc.read(7_000_500).t_ns == 7_000_500  # thawed


def test_frozen_from_the_start_gives_nothing() -> None:
    frozen = np.zeros(10, dtype=bool)
    frozen[:2] = True
    adc = make(frozen=frozen)
    assert adc.read(1_500_000) is None
    assert adc.read(2_000_500).t_ns == 2_000_500


def test_validation() -> None:
    t = np.array([0, 1, 1], dtype=np.int64)
    with pytest.raises(ValueError, match="strictly increasing"):
        ReplayAdc(CH, t, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        ReplayAdc(CH, np.arange(3, dtype=np.int64), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="integer"):
        ReplayAdc(CH, np.arange(3.0), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="frozen"):
        ReplayAdc(CH, np.arange(3, dtype=np.int64), np.zeros((3, 3)), np.zeros(2, bool))


def test_sample_times_are_exact() -> None:
    t = sample_times_ns(150, 10**9)
    assert t.dtype == np.int64 and t.size == 150 and t[-1] == (149 * 10**9) // 150
    assert sample_times_ns(1000, 0).size == 0


def test_read_is_cheap() -> None:
    n = 60_000
    adc = ReplayAdc(CH, sample_times_ns(1000, n * 1_000_000), np.zeros((n, 3)))
    reads = [(k * 10**9) // 150 for k in range(9000)]
    t0 = time.process_time()   # CPU time: what the reads cost, however loaded the machine is
    for now in reads:
        adc.read(now)
    per_read_us = (time.process_time() - t0) / len(reads) * 1e6
    assert per_read_us < 50  # generous: a smoke test, not a benchmark (~1-2 us here)


class TestReplayAdcContract(AdcSourceContract):
    """The seam's contract on the replay (samples at 500 ns + k ms)."""

    CHANNELS = CH

    def make(self) -> ReplayAdc:
        return make()

    def take_samples(self, src: AdcSource) -> int:
        return 2_000_500  # the replay's samples are there from the start: three by now

    def released(self, src: AdcSource) -> bool:
        assert isinstance(src, ReplayAdc)
        return len(src) == 0 and src.read(10**12) is None


class TestBlockReplayAdcContract(AdcSourceContract):
    """The seam's contract on the block replay; closing it closes the block stream."""

    CHANNELS = CH

    def make(self) -> BlockReplayAdc:
        self.stream_closed = False

        def blocks() -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
            try:
                for k in range(0, 10, 2):  # two samples a block, 500 ns + k ms
                    t = np.arange(k, k + 2, dtype=np.int64) * 1_000_000 + 500
                    yield t, np.full((2, 3), float(k)), np.zeros(2, dtype=bool)
            finally:
                self.stream_closed = True
        return BlockReplayAdc(CH, blocks())

    def take_samples(self, src: AdcSource) -> int:
        return 2_000_500  # across the first two blocks

    def released(self, src: AdcSource) -> bool:
        return self.stream_closed


def test_closing_a_block_replay_before_its_end_closes_the_stream_once() -> None:
    ended = []

    def blocks() -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        try:
            yield np.array([0], dtype=np.int64), np.zeros((1, 3)), np.zeros(1, dtype=bool)
            yield np.array([10], dtype=np.int64), np.ones((1, 3)), np.zeros(1, dtype=bool)
        finally:
            ended.append(True)

    with BlockReplayAdc(CH, blocks()) as adc:
        assert adc.read(5) == AdcSample(0, (0.0, 0.0, 0.0)) and ended == []
    adc.close()
    assert ended == [True]


def _blocks(t: np.ndarray, frozen: np.ndarray, size: int,
            ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    vals = np.arange(t.size * 3, dtype=float).reshape(-1, 3)
    for a in range(0, t.size, size):
        yield t[a:a + size], vals[a:a + size], frozen[a:a + size]


@pytest.mark.parametrize("block", [None, 1, 3, 7])
def test_next_sample_is_the_first_taken_after_any_time_never_a_frozen_one(
        block: int | None) -> None:
    """What the intent step is scheduled on: the first sample taken (not frozen) strictly
    after ``after_ns``, asked forwards, backwards and past the end; the same from a
    block stream of any block size as from the whole replay, against a brute force."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.integers(1, 5_000, 60)).astype(np.int64)
    frozen = rng.random(60) < 0.3
    taken = t[~frozen]
    if block is None:
        adc: AdcSource = ReplayAdc(CH, t, np.zeros((60, 3)), frozen)
    else:
        adc = BlockReplayAdc(CH, _blocks(t, frozen, block))
    asks = [*range(-1, int(t[-1]) + 10, 997), int(t[5]), int(t[5]) - 1, 0, *map(int, t)]
    for after in asks:
        later = taken[taken > after]
        want = int(later[0]) if later.size else None
        assert adc.next_sample_ns(after) == want, (after, block)
    adc.close()
