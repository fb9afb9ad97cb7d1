"""Rerun trace of a run: the signal table, events and CAN statistics with a ready layout.

A :class:`TraceWriter` is a trace sink on the same seam as the CSV writer: it takes
the recorder's column chunks (usable directly as ``SignalRecorder(on_chunk=...)``),
buffers them and sends them with ``send_columns`` on two timelines, ``sim_time``
(duration, s since the run started) and ``tick`` (sequence, the row index of the
signal table). Each trace has its own in-memory ``RecordingStream`` saved to one
``.rrd`` file with the default blueprint of :func:`default_blueprint`; the file's
footer is written by :meth:`TraceWriter.close` (also on exceptions and Ctrl-C when
used as a context manager). The layout (entity paths, colours, views): :mod:`hil.outputs.trace_layout`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Self

import can
import numpy as np
import rerun as rr

from firmware_bridge.config import RiderProfile, VehicleConfig
from hil.outputs.trace_layout import (
    APPLICATION_ID,
    HEADING_STRIDE_TICKS,
    PATH_STRIDE_TICKS,
    SERIES_GROUPS,
    STATE_LUT,
    STEP_SERIES,
    CourseMarker,
    default_blueprint,
    log_static,
    recording_id_for,
    series_style,
)
from hil.record.can_stats import FrameStats, frame_bits, window_counts
from hil.record.signals import Event, EventKind, Signals
from hil.record.spill import Spill

#: the recorder's default chunk: smaller writes are buffered until this many rows
FLUSH_ROWS = 8192
#: CAN statistics window, s
CAN_WINDOW_S = 0.1


class TraceWriter:
    """Writes one scenario's trace to ``path`` (``.rrd``); see the module docstring.

    Raises:
        OSError: the file cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        scenario_name: str,
        vehicle: VehicleConfig,
        profile: RiderProfile,
        adc_channels: Sequence[str],
        course_markers: Iterable[CourseMarker] | None = None,
        recording_id: str | None = None,
        live_url: str | None = None,
        flush_rows: int = FLUSH_ROWS,
    ) -> None:
        """``recording_id`` defaults to :func:`recording_id_for` ``(scenario_name)``.
        ``live_url``: also stream to the Rerun viewer or server at this gRPC URL (the
        recording gets two sinks, the file and the URL; see :mod:`hil.outputs.live`).
        ``flush_rows``: rows buffered before they are sent."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._vehicle = vehicle
        self._profile = profile
        self._adc = tuple(adc_channels)
        self._pending: list[dict[str, np.ndarray]] = []
        self._pending_rows = 0
        self._rows = 0
        #: every sent row's time (on disk in a long run), for the tick at a CAN window
        self._times = Spill(np.float64)
        self._t_first: float | None = None
        self._last_step: dict[str, float] = {}
        self._closed = False
        rid = recording_id or recording_id_for(scenario_name)
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
        self._flush_rows = max(1, flush_rows)
        if live_url is None:
            self._rec.save(self.path, default_blueprint=default_blueprint())
        else:
            self._rec.set_sinks(rr.FileSink(self.path), rr.GrpcSink(live_url),
                                default_blueprint=default_blueprint())
        self._rec.send_recording_name(scenario_name)
        log_static(self._rec, scenario_name, vehicle, profile, self._adc,
                   list(course_markers or ()))

    # -- public API ---------------------------------------------------------------
    def write_chunk(self, columns: dict[str, np.ndarray]) -> None:
        """Add rows of the signal table (``{column: array (T,)}``, ``column_names`` keys).

        Rows are buffered (copied) and sent once ``flush_rows`` are pending.

        Raises:
            RuntimeError: the writer is closed.
            KeyError: a signal column is missing.
        """
        if self._closed:
            raise RuntimeError(f"trace {self.path} is closed")
        n = len(columns["t_s"])
        if n == 0:
            return
        self._pending.append({k: np.array(v, dtype=np.float64) for k, v in columns.items()})
        self._pending_rows += n
        if self._pending_rows >= self._flush_rows:
            self._send_pending()

    def write_series(self, entity: str, t_s: np.ndarray, values: np.ndarray) -> None:
        """A scalar series of the bench's own (``values`` (T,) at run times ``t_s``, s)
        under ``entity``, on the signal rows' timelines."""
        if self._closed:
            raise RuntimeError(f"trace {self.path} is closed")
        self._send_pending()
        t = np.asarray(t_s, dtype=np.float64)
        if len(t) == 0:
            return
        self._rec.send_columns(entity, indexes=self._indexes(t, self._ticks_at(t)),
                               columns=rr.Scalars.columns(
                                   scalars=np.asarray(values, dtype=np.float64)))

    def write_events(self, events: Iterable[Event]) -> None:
        """Log events as ``events/<kind>`` text logs at their time (level INFO/WARN/ERROR);
        the typed causes of faults also as ``events/fault_cause`` values (kind by name
        and code, subject, value, bound, unit)."""
        by_kind: dict[EventKind, list[Event]] = {}
        faults: list[Event] = []
        for ev in sorted(events, key=lambda e: e.t_s):
            by_kind.setdefault(ev.kind, []).append(ev)
            if ev.fault is not None:
                faults.append(ev)
        if faults:
            self._write_fault_causes(faults)
        for kind, evs in by_kind.items():
            t = np.array([e.t_s for e in evs])
            self._rec.send_columns(
                f"events/{kind}",
                indexes=self._indexes(t, self._ticks_at(t)),
                columns=rr.TextLog.columns(
                    text=[f"[{kind}] {e.text}" for e in evs], level=[e.level for e in evs]
                ),
            )

    def _write_fault_causes(self, evs: list[Event]) -> None:
        causes = [e.fault for e in evs if e.fault is not None]
        t = np.array([e.t_s for e in evs])
        nan = float("nan")
        self._rec.send_columns(
            "events/fault_cause",
            indexes=self._indexes(t, self._ticks_at(t)),
            columns=rr.AnyValues.columns(
                kind=[c.kind.name.lower() for c in causes],
                code=[int(c.kind) for c in causes],
                subject=[c.subject for c in causes],
                value=[nan if c.value is None else c.value for c in causes],
                bound=[nan if c.bound is None else c.bound for c in causes],
                unit=[c.unit for c in causes]),
        )

    def write_can_stats(self, log_path: str | Path, *, first_frame_t_s: float = 0.0) -> None:
        """Log CAN bus load (%) and frames per arbitration id per 100 ms window.

        Reads ``log_path`` (.blf or .asc) with ``can.LogReader``. Log timestamps are
        taken relative to the first frame (python-can's ASC/BLF readers do so), which
        was sent at sim time ``first_frame_t_s`` (s). Bits per frame from
        :func:`frame_bits`, bitrate from ``vehicle.can.bitrate`` (bit/s). Error frames
        are not counted; a frame logged twice (sent and echoed) counts twice.

        Raises:
            OSError, ValueError: the log cannot be read.
        """
        stamps: list[float] = []
        ids: list[int] = []
        bits: list[int] = []
        with can.LogReader(str(log_path)) as reader:
            for msg in reader:
                if msg.is_error_frame:
                    continue
                stamps.append(msg.timestamp)
                ids.append(msg.arbitration_id)
                bits.append(frame_bits(msg.dlc, extended=msg.is_extended_id,
                                       remote=msg.is_remote_frame))
        if not stamps:
            return
        t = np.asarray(stamps) - stamps[0] + first_frame_t_s
        self.write_can_frames(t, np.asarray(ids), np.asarray(bits, dtype=np.float64))

    def write_frame_stats(self, stats: FrameStats) -> None:
        """:meth:`write_can_frames` from frames collected during the run (times in run s),
        read in blocks."""
        self._write_windows(window_counts(stats.blocks, CAN_WINDOW_S))

    def write_can_frames(self, t: np.ndarray, id_arr: np.ndarray, bits: np.ndarray) -> None:
        """Log CAN bus load (%) and frames per id per 100 ms window, from per-frame
        arrays: time (s, run time), arbitration id, bits on the wire."""
        block = (np.asarray(t, dtype=np.float64), np.asarray(id_arr), np.asarray(bits))
        self._write_windows(window_counts(lambda: [block], CAN_WINDOW_S))

    def _write_windows(self, windows: tuple[int, np.ndarray, dict[int, np.ndarray]] | None
                       ) -> None:
        if windows is None:
            return
        w0, bits_win, per_id = windows
        n_win = bits_win.size
        t_win = (w0 + np.arange(n_win)) * CAN_WINDOW_S
        idx = self._indexes(t_win, self._ticks_at(t_win))
        load = bits_win * (100.0 / (self._vehicle.can.bitrate * CAN_WINDOW_S))
        self._rec.send_columns("can/bus_load", indexes=idx, columns=rr.Scalars.columns(scalars=load))
        lines = ["| id | frames | frames/s |", "| --- | ---: | ---: |"]
        span_s = n_win * CAN_WINDOW_S
        for aid, n_frames in per_id.items():
            name = f"0x{int(aid):03X}"
            counts = n_frames.astype(np.float64)
            series_style(self._rec, f"can/frames/{name}", [name], [None], step=True)
            self._rec.send_columns(f"can/frames/{name}", indexes=idx,
                                   columns=rr.Scalars.columns(scalars=counts))
            lines.append(f"| {name} | {int(counts.sum())} | {counts.sum() / span_s:.1f} |")
        lines.append(f"\nmean bus load {load.mean():.1f} %, max {load.max():.1f} % "
                     f"at {self._vehicle.can.bitrate} bit/s")
        self._rec.log("summary/can", rr.TextDocument("\n".join(lines),
                                                     media_type=rr.MediaType.MARKDOWN), static=True)

    def close(self) -> None:
        """Send what is buffered, draw reference lines, write the footer. Safe twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._send_pending()
            self._finish_series()
        finally:
            self._times.close()
            self._rec.flush()
            self._rec.disconnect()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- internals ----------------------------------------------------------------
    @staticmethod
    def _indexes(t_s: np.ndarray, ticks: np.ndarray) -> list[rr.TimeColumn]:
        ns = np.rint(np.asarray(t_s, dtype=np.float64) * 1e9).astype("timedelta64[ns]")
        return [rr.TimeColumn("sim_time", duration=ns),
                rr.TimeColumn("tick", sequence=np.asarray(ticks, dtype=np.int64))]

    def _ticks_at(self, t_s: np.ndarray) -> np.ndarray:
        """The signal row at or before each time (0 before the first row): the rows at
        or before it counted block by block (the row times are increasing)."""
        t_s = np.asarray(t_s, dtype=np.float64)
        count = np.zeros(len(t_s), dtype=np.int64)
        for block in [*self._times.blocks(), *(c["t_s"] for c in self._pending)]:
            count += np.searchsorted(block, t_s, side="right")
        return np.maximum(count - 1, 0)

    def _send_pending(self) -> None:
        if not self._pending:
            return
        cols = {k: np.concatenate([c[k] for c in self._pending]) for k in self._pending[0]}
        self._pending, self._pending_rows = [], 0
        self._send(cols)
        self._rec.flush(timeout_sec=0.0)  # hand over to the file sink: a crash keeps it

    def _send(self, c: dict[str, np.ndarray]) -> None:
        n = len(c["t_s"])
        ticks = np.arange(self._rows, self._rows + n, dtype=np.int64)
        idx = self._indexes(c["t_s"], ticks)
        g = self._vehicle.geometry
        nan = np.full(n, np.nan)
        wl, wr = c.get("wheel_left_meas_radps", nan), c.get("wheel_right_meas_radps", nan)
        c = {"v_meas": g.wheel_radius_m * (wl + wr) / 2.0,
             "omega_meas": g.wheel_radius_m * (wr - wl) / g.track_m, **c}
        for entity, cols in SERIES_GROUPS.items():
            if entity == "input/adc":
                cols = tuple(f"adc_{ch}" for ch in self._adc)
            if not cols or not any(k in c for k in cols):
                continue  # a table without these signals (a captured CAN log)
            values = np.stack([c.get(k, nan) for k in cols], axis=1)
            self._rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(
                scalars=values[:, 0] if len(cols) == 1 else values))
        for entity, (col, _) in STEP_SERIES.items():
            if col in c:
                self._send_steps(entity, c[col], c["t_s"], ticks)
        self._send_path(c, ticks)
        self._times.append(c["t_s"])
        if self._t_first is None:
            self._t_first = float(c["t_s"][0])
        self._t_last = float(c["t_s"][-1])
        self._rows += n

    def _send_steps(self, entity: str, x: np.ndarray, t: np.ndarray, ticks: np.ndarray) -> None:
        prev = self._last_step.get(entity)
        change = np.empty(len(x), dtype=bool)
        change[0] = prev is None or x[0] != prev
        change[1:] = x[1:] != x[:-1]
        self._last_step[entity] = float(x[-1])
        if change.any():
            self._rec.send_columns(entity, indexes=self._indexes(t[change], ticks[change]),
                                   columns=rr.Scalars.columns(scalars=x[change]))

    def _send_path(self, c: dict[str, np.ndarray], ticks: np.ndarray) -> None:
        if "x_m" not in c:
            return
        if "state" in c:
            state = np.clip(np.nan_to_num(c["state"], nan=0).astype(np.int64), 0,
                            len(STATE_LUT) - 1)
        else:  # no controller state known (a captured log without status frames): grey
            state = np.zeros(len(ticks), dtype=np.int64)
        xy = np.stack([c["x_m"], c["y_m"]], axis=1)
        sel = ticks % PATH_STRIDE_TICKS == 0
        if sel.any():
            self._rec.send_columns("path/world/trail", indexes=self._indexes(c["t_s"][sel],
                                   ticks[sel]), columns=rr.Points2D.columns(
                positions=xy[sel], colors=STATE_LUT[state[sel]], radii=np.full(sel.sum(), 0.02)))
        sel = ticks % HEADING_STRIDE_TICKS == 0
        if sel.any():
            h = c["heading_rad"][sel]
            vec = 0.25 * np.stack([np.cos(h), np.sin(h)], axis=1)
            self._rec.send_columns("path/world/heading", indexes=self._indexes(c["t_s"][sel],
                                   ticks[sel]), columns=rr.Arrows2D.columns(
                origins=xy[sel], vectors=vec, colors=STATE_LUT[state[sel]]))

    def _finish_series(self) -> None:
        """Reference lines across the run and the last value of each step series."""
        if self._t_first is None:
            return
        t_end = self._t_last
        t = np.array([self._t_first, t_end])
        idx = self._indexes(t, np.array([0, self._rows - 1]))
        refs = {
            "pressure/cop/beta": np.tile(np.asarray(self._profile.beta, float), (2, 1)),
            "pressure/drive/p_neutral": np.full(2, self._vehicle.intent.p_neutral),
            "input/thumbs/threshold": np.full(2, self._vehicle.safety.thumb_press_threshold),
        }
        for entity, values in refs.items():
            self._rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=values))
        end_idx = self._indexes(np.array([t_end]), np.array([self._rows - 1]))
        for entity, last in self._last_step.items():
            self._rec.send_columns(entity, indexes=end_idx,
                                   columns=rr.Scalars.columns(scalars=np.array([last])))


def write_trace(
    path: str | Path,
    signals: Signals,
    *,
    scenario_name: str,
    vehicle: VehicleConfig,
    profile: RiderProfile,
    course_markers: Iterable[CourseMarker] | None = None,
    can_log: str | Path | None = None,
    recording_id: str | None = None,
) -> Path:
    """Write a finished :class:`Signals` (and its events, and a CAN log if given) to ``path``.

    Raises:
        OSError: the file cannot be written or the CAN log read.
    """
    with TraceWriter(path, scenario_name=scenario_name, vehicle=vehicle, profile=profile,
                     adc_channels=signals.adc_channels, course_markers=course_markers,
                     recording_id=recording_id) as tw:
        tw.write_chunk(signals.columns)
        tw.write_events(signals.events)
        if can_log is not None:
            tw.write_can_stats(can_log)
    return Path(path)


__all__ = ["CAN_WINDOW_S", "FLUSH_ROWS", "TraceWriter", "write_trace"]
