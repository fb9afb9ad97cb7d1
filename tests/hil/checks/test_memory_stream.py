"""Bounded memory (docs/memory.md): every streaming pass over the signal table gives
what the same pass gives over the whole table in one chunk, wherever the chunk
boundaries fall; the pairwise sums are numpy's, bit for bit; signals.csv written
chunk by chunk is the same bytes; the recorder hands every row over exactly once.

Random tables are small (at most 60 rows) and the chunk boundaries random, so the
carries across boundaries (previous row, open latencies, interlock epochs, the
look-back window of the gate, the pairs of the metrics) are all exercised.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from hil.checks.always_on import CheckStream, run_checks
from hil.checks.base import CheckContext
from hil.checks.expectations import ExpectStream, evaluate
from hil.checks.golden import GoldenStream, stream_digest
from hil.checks.metrics import METRIC_COLUMNS, MetricsStream, metrics_from_columns
from hil.record.can_stats import FrameStats, window_counts
from hil.record.signals import BASE_COLUMNS, CsvSink, SignalRecorder, Signals, column_names
from hil.record.spill import Spill, pairwise_sum

VEHICLE = load_vehicle("qolo")
FAST = settings(max_examples=80, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _runs(rng: np.random.Generator, n: int, values: list[float]) -> np.ndarray:
    """``n`` values in runs (flags and states hold for a while, as in a run)."""
    lengths = rng.integers(1, 13, size=n + 1)
    picks = rng.choice(np.asarray(values, dtype=np.float64), size=n + 1)
    return np.repeat(picks, lengths)[:n]


@st.composite
def tables(draw: st.DrawFn, max_rows: int = 60) -> Signals:
    """A random signal table: increasing times (mostly one motion tick apart), 0/1
    flags, states, commands around and beyond the limits, a NaN now and then. Drawn
    from a seed (numpy), so generating one costs microseconds."""
    n = draw(st.integers(0, max_rows))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    dt = rng.choice([0.002, 0.002, 0.002, 0.001, 0.004, 0.3], size=n)
    cols = {c: np.zeros(n) for c in BASE_COLUMNS}
    cols["t_s"] = np.cumsum(dt) - (dt[0] if n else 0.0)
    cols["state"] = _runs(rng, n, [0, 1, 2, 3, 3, 3, 4, 6])
    for c in ("backward_gate", "fault_latched", "intent_active"):
        cols[c] = _runs(rng, n, [0.0, 1.0])
    for c in ("cmd_frames_left", "cmd_frames_right"):
        cols[c] = _runs(rng, n, [1.0, 1.0, 1.0, 0.0, 2.0])
    vals = [0.0, 0.0, 1e-7, 0.001, -0.001, 0.04, -0.06, 0.3, -0.3, -0.71, 1.2, 1.6, 20.0]
    for c in ("v_cmd_mps", "omega_cmd_radps", "v_ref_mps", "omega_ref_radps",
              "wheel_left_cmd_radps", "wheel_right_cmd_radps", "cop", "x_m", "y_m",
              "heading_rad"):
        cols[c] = _runs(rng, n, vals)
    cols["pressure"] = _runs(rng, n, [0.0, 100.0, 699.0, 701.0, 2000.0])
    if n and rng.random() < 0.5:
        c = ("v_cmd_mps", "omega_cmd_radps", "v_ref_mps")[int(rng.integers(3))]
        cols[c][int(rng.integers(n))] = np.nan
    return Signals(columns=cols, adc_channels=())


@st.composite
def cuts(draw: st.DrawFn, n: int) -> list[int]:
    """Chunk boundaries of a table of ``n`` rows (empty chunks included)."""
    return sorted({0, n, *draw(st.lists(st.integers(0, n), max_size=6))})


def chunks(sig: Signals, bounds: list[int]) -> list[dict[str, np.ndarray]]:
    return [{k: v[lo:hi] for k, v in sig.columns.items()}
            for lo, hi in itertools.pairwise(bounds)]


def _same(a: object, b: object) -> None:
    assert repr(a) == repr(b)  # NaN == NaN, -0.0 != 0.0: bit for bit as reported


@FAST
@given(st.data())
def test_checks_streamed_in_any_chunks_equal_the_whole_table(data: st.DataObject) -> None:
    sig = data.draw(tables())
    faults = data.draw(st.lists(st.tuples(
        st.floats(0, 0.2), st.sampled_from(["sensor_nan", "drive_silent", "can_send_failure"]),
        st.sampled_from([None, 0.0, 0.01, 0.05])), max_size=3))
    ctx = CheckContext.from_vehicle(VEHICLE, [(t, None, k, r) for t, k, r in faults],
                                    time_tolerance_s=data.draw(st.sampled_from([0.0, 0.003])),
                                    realtime=data.draw(st.booleans()))
    stream = CheckStream(ctx, sig.columns)
    for c in chunks(sig, data.draw(cuts(len(sig)))):
        stream.feed(c)
    _same(stream.results(sig.events), run_checks(sig, ctx))


expectations = st.sampled_from([
    {"check": "bounds", "signal": "v_cmd_mps", "min": -0.5, "max": 1.3, "from_s": 0.01},
    {"check": "bounds", "signal": "pressure", "max": 700.0, "until_s": 0.05},
    {"check": "state_at", "t_s": 0.02, "state": "DRIVING"},
    {"check": "reaches", "signal": "v_cmd_mps", "value": 0.3, "tolerance": 0.01,
     "within_s": 0.05, "from_s": 0.01},
    {"check": "never", "signal": "omega_cmd_radps", "op": "<", "value": -0.3},
    {"check": "always", "signal": "v_cmd_mps", "op": ">=", "value": 0.0, "from_s": 0.02,
     "until_s": 0.1},
    {"check": "always", "signal": "no_such_signal", "op": ">", "value": 0.0},
])


@FAST
@given(st.data())
def test_expectations_streamed_in_any_chunks_equal_the_whole_table(data: st.DataObject) -> None:
    from pydantic import TypeAdapter

    from hil.scenario.expect import Expectation
    adapter: TypeAdapter[Expectation] = TypeAdapter(Expectation)
    sig = data.draw(tables())
    es = [adapter.validate_python({"name": f"e{i}", **e})
          for i, e in enumerate(data.draw(st.lists(expectations, max_size=4)))]
    stream = ExpectStream(es, sig.columns)
    for c in chunks(sig, data.draw(cuts(len(sig)))):
        stream.feed(c)
    _same(stream.results(), evaluate(es, sig))


@FAST
@given(st.data())
def test_metrics_streamed_in_any_chunks_equal_the_whole_table(data: st.DataObject) -> None:
    sig = data.draw(tables())
    window = data.draw(st.sampled_from([None, (0.01, 0.05), (0.0, 10.0)]))
    stream = MetricsStream(p_max=2000.0, window_s=window)
    for c in chunks(sig, data.draw(cuts(len(sig)))):
        stream.feed({k: c[k] for k in METRIC_COLUMNS})
    _same(stream.finish(), metrics_from_columns(sig.columns, p_max=2000.0, window_s=window))


@FAST
@given(st.data())
def test_golden_stream_in_any_chunks_equals_the_whole_table(data: st.DataObject) -> None:
    sig = data.draw(tables())
    g = GoldenStream(step=data.draw(st.integers(1, 7)))
    for c in chunks(sig, data.draw(cuts(len(sig)))):
        g.feed(c)
    whole = GoldenStream(step=g.step)
    whole.feed(sig.columns)
    a, b = g.arrays(), whole.arrays()
    assert all(a[k].tobytes() == b[k].tobytes() for k in a) and g.rows == len(sig)
    assert stream_digest(g) == stream_digest(whole)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 3000), st.integers(0, 3000), st.integers(0, 2**32 - 1))
def test_pairwise_sum_is_numpys_sum_bit_for_bit(lo: int, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(6000) * 10.0 ** rng.uniform(-6, 6, 6000)
    assert pairwise_sum(lambda i, m: a[i:i + m], lo, n, leaf=128) == np.add.reduce(a[lo:lo + n])


def test_a_spill_on_disk_reads_back_and_sums_as_in_memory() -> None:
    rng = np.random.default_rng(1)
    a = rng.standard_normal(150_000)
    s = Spill()
    for lo in range(0, a.size, 8192):
        s.append(a[lo:lo + 8192])
    assert s._file is not None  # past SPILL_ITEMS: on disk
    assert s.read(70_000, 5).tolist() == a[70_000:70_005].tolist()
    assert np.concatenate(list(s.blocks())).tobytes() == a.tobytes()
    assert s.sum(3, 140_001) == np.add.reduce(a[3:140_004])
    s.close()


@settings(FAST, max_examples=30)
@given(data=st.data())
def test_csv_streamed_in_any_chunks_is_the_same_bytes(data: st.DataObject,
                                                      tmp_path_factory: object) -> None:
    sig = data.draw(tables(max_rows=30))
    tmp = Path(tmp_path_factory.mktemp("csv"))  # type: ignore[attr-defined]
    sink = CsvSink(tmp / "a.csv", sig.names)
    for c in chunks(sig, data.draw(cuts(len(sig)))):
        sink.write_chunk(c)
    sink.close()
    sig.write_csv(tmp / "b.csv")
    assert (tmp / "a.csv").read_bytes() == (tmp / "b.csv").read_bytes()


@given(st.integers(0, 40), st.integers(1, 7), st.lists(st.integers(0, 40), max_size=3))
def test_a_streaming_recorder_hands_every_row_over_once(n: int, chunk_rows: int,
                                                        flush_at: list[int]) -> None:
    names = column_names(("a",))
    rec = SignalRecorder(("a",), chunk_rows=chunk_rows, keep=False)
    got: list[dict[str, np.ndarray]] = []
    rec.add_sink(got.append)
    for i in range(n):
        rec.append(tuple(float(i * 100 + j) for j in range(len(names))))
        if i in flush_at:
            rec.flush()
    rec.flush()
    rec.flush()
    t = np.concatenate([c["t_s"] for c in got]) if got else np.empty(0)
    assert t.tolist() == [float(i * 100) for i in range(n)] and len(rec) == n
    assert all(c["adc_a"].flags.c_contiguous for c in got)


frames = st.lists(st.tuples(st.floats(0, 30, allow_nan=False), st.sampled_from([0x00D, 0x029, 0x7E0]),
                            st.integers(0, 8), st.booleans()), max_size=50)


@settings(max_examples=50)
@given(frames, st.lists(st.integers(0, 50), max_size=4))
def test_frame_stats_spilled_anywhere_count_the_same_windows(msgs: list[tuple[float, int, int,
                                                                             bool]],
                                                             spill_at: list[int]) -> None:
    kept, spilled = FrameStats(), FrameStats()
    for k, (t, aid, dlc, err) in enumerate(sorted(msgs)):
        m = can.Message(timestamp=t, arbitration_id=aid, is_extended_id=False, dlc=dlc,
                        data=bytes(dlc), is_error_frame=err)
        kept(m)
        spilled(m)
        if k in spill_at:
            spilled.spill()
    a, b = kept.arrays(), spilled.arrays()
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))
    wa, wb = window_counts(kept.blocks, 0.1), window_counts(spilled.blocks, 0.1)
    assert (wa is None) == (wb is None) and len(kept) == len(spilled)
    if wa is not None and wb is not None:
        assert wa[0] == wb[0] and wa[1].tobytes() == wb[1].tobytes()
        assert {k: v.tolist() for k, v in wa[2].items()} == {k: v.tolist() for k, v in wb[2].items()}


SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


@pytest.mark.parametrize("name", ["faults/sensor_stuck.yaml", "faults/sensor_stale.yaml",
                                  "postures/raw_channels.yaml"])
@settings(max_examples=4, deadline=None)
@given(block=st.integers(5, 700), seed=st.integers(0, 2**32 - 1))
def test_a_streamed_stimulus_serves_the_samples_of_the_whole_one(name: str, block: int,
                                                                 seed: int) -> None:
    from hil.scenario.load import load_scenario
    from hil.scenario.replay_adc import BlockReplayAdc, ReplayAdc
    from hil.scenario.stimulus import StreamedStimulus, build_stimulus
    scn = load_scenario(SCENARIOS / name)
    res = scn.resolved
    assert res.profile is not None
    whole = build_stimulus(scn, res.vehicle, res.profile, np.random.default_rng(seed))
    parts = list(StreamedStimulus(scn, res.vehicle, res.profile, np.random.default_rng(seed),
                                  block=block))
    for k, arr in enumerate((whole.t_ns, whole.values, whole.frozen)):
        assert np.concatenate([p[k] for p in parts]).tobytes() == arr.tobytes()
    a = ReplayAdc(res.vehicle.channels, whole.t_ns, whole.values, whole.frozen)
    b = BlockReplayAdc(res.vehicle.channels, parts)
    for now in range(0, round(scn.duration_s * 1e9), 2_000_000):  # every motion tick
        x, y = a.read(now), b.read(now)
        assert (x is None and y is None) or (x is not None and y is not None and (
            x.t_ns, repr(x.values)) == (y.t_ns, repr(y.values))), now
