"""Process mode's Rerun trace, written after the run from the observed table."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np

from firmware_bridge.config import RiderProfile, VehicleConfig
from hil.record.signals import Signals
from hil.scenario import schema as sc


def write_observed_trace(path: Path, full: Signals, frames: list[can.Message],
                         t0_real: float | None, *, scn: sc.Scenario, name: str,
                         vehicle: VehicleConfig, profile: RiderProfile,
                         pins: dict[str, np.ndarray] | None = None) -> Path:
    """The Rerun trace of a process run (:mod:`hil.outputs.trace`, the in-process layout and
    blueprint), written after the run from the observed table ``full``: the columns the bus
    cannot show (:data:`NOT_OBSERVABLE`) are NaN (drawn as gaps), the events, and the CAN
    statistics from the frames seen on the bus (receive times, ``t0_real`` = run time 0);
    with ``pins`` (``--stimulus dac``: :meth:`hil.dut.pins.chain.DacChain.table`) the
    ``pins/<channel>/{scripted_mv,dac_code,pin_mv,read_mv}`` series at each conversion.
    Closed (footer written) also when a write fails.

    Raises:
        OSError: the file cannot be written.
    """
    from hil.outputs.trace import TraceWriter  # the Rerun SDK only when tracing
    from hil.outputs.trace_layout import CourseMarker
    from hil.record.can_stats import frame_bits

    with TraceWriter(path, scenario_name=name, vehicle=vehicle, profile=profile,
                     adc_channels=full.adc_channels,
                     course_markers=[CourseMarker(m.x_m, m.y_m, m.name)
                                     for m in scn.markers]) as tw:
        tw.write_chunk(full.columns)
        tw.write_events(full.events)
        if pins is not None:
            for k, ch in enumerate(full.adc_channels):
                rows = pins["channel"] == k
                for col in ("scripted_mv", "dac_code", "pin_mv", "read_mv"):
                    tw.write_series(f"pins/{ch}/{col}", pins["t_s"][rows], pins[col][rows])
        kept = [m for m in frames if not m.is_error_frame]
        if kept:
            t0 = t0_real if t0_real is not None else kept[0].timestamp
            tw.write_can_frames(
                np.array([m.timestamp - t0 for m in kept], dtype=np.float64),
                np.array([m.arbitration_id for m in kept], dtype=np.int64),
                np.array([frame_bits(m.dlc, extended=m.is_extended_id,
                                     remote=m.is_remote_frame) for m in kept],
                         dtype=np.float64))
    return path


__all__ = ["write_observed_trace"]
