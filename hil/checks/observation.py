"""How the bench observes a controller that runs as its own process: the
``observation:`` section of the bench config file (:class:`ObservationParams`,
part of :class:`~hil.checks.bench.BenchParams`, ``--bench-config FILE``).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class ObservationParams(BaseModel):
    """How exactly the bench sees a controller running as its own process
    (``hil run --dut process``, ``hil bench --dut process``; docs/observing.md): the
    ``observation:`` section of the bench config file. Not read by the controller
    (vehicle files held it once; they are refused with it now). The defaults are
    those of a loopback bus on the bench PC (``scenarios/process/``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    delivery_tolerance_s: float = Field(default=0.004, ge=0, le=10.0, allow_inf_nan=False)
    """frames are stamped when received and samples reach the controller over a
    socket: an observed time may differ from the controller's own by this much (s)"""
    send_spread_ns: int = Field(default=500_000, ge=0, le=1_000_000_000)
    """a motion tick is seen when its first command frame is received: after the
    tick's start come the controller's computation before the send and the delivery,
    which vary by up to this much (ns); added to the bench's jitter_bound_ns for
    cycle.jitter judged from the bus (hil/checks/observed_cycle.py)"""
    program_start_timeout_s: float = Field(default=30.0, gt=0, le=600.0, allow_inf_nan=False)
    """the program's first frame on the bus must come this long after it is started
    (s): its Python start-up, imports and drive start-up; else the run ends with
    "sent no frame" (a sanity bound on start-up, not a timing check)"""
    program_stop_timeout_s: float = Field(default=10.0, gt=0, le=600.0, allow_inf_nan=False)
    """after the end's SIGTERM, the program must exit within this long (s) beyond its
    flight recorder's own bound on closing (the vehicle's ``recorder.close_timeout_s``,
    when it records): its controlled stop and exit; else the bench kills it (SIGKILL)
    and the run fails ``bench.completed`` (a sanity bound, not a timing check)"""


__all__ = ["ObservationParams"]
