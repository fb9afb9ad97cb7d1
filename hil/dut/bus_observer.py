"""What the bench can know of a controller from the bus alone (process mode's eyes).

When the controller runs as its own process (``qolo-controller``), the bench sees
it only through CAN frames: its status frame (``qolo_controller.dbc``) and its
velocity commands to the drives, beside the drives' own frames.
:class:`BusObserver` turns that frame stream into per-tick observations, one per
controller motion tick (a tick is the pair of velocity commands the controller
sends to the two drives, grouped by time). The controller sends its status
frame right after the tick's commands, so it belongs to that tick (``status_fresh``).

Observed on the bus (and how exactly):

* ``v_cmd_mps``, ``omega_cmd_radps``, ``wheel_*_cmd_radps``: from the velocity
  commands, every tick (ODrive Set_Input_Vel: float32, equal to the controller's
  values to float32 precision; CiA 402 RPDO1 target velocity: the drive's integer
  unit, rpm or increments/s);
* ``cmd_frames_left/right``: velocity commands per drive in the tick;
* ``state``, ``fault_latched`` (cause != NONE), ``fault_cause``,
  ``backward_gate``, ``intent_active``, ``cop``, ``pressure``: from the latest
  status frame, held between frames (``status.period_ns``, 20 ms by default;
  quantised to the DBC's scales);
* ``wheel_*_meas_radps``: from the drives' velocity feedback (latest; ODrive
  encoder estimates, CiA 402 TPDO1 velocity actual value).

Not on the bus, so the bench's own in process mode: the ADC channel values and
thumb pressures (the bench injects them), the plant's pose, and v_ref/ω_ref (the
controller's reference before limiting is not published).

The drives' frames are read by the decoder of the vehicle's drive protocol
(:mod:`hil.dut.drive_frames`: ODrive CAN Simple and CiA 402, :data:`OBSERVED_PROTOCOLS`);
a vehicle of another drive protocol is refused in one line
(:func:`observer_unsupported`), never observed as if it were one of those.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from firmware_bridge.can.adc_debug import ADC_DEBUG_FRAME_ID
from firmware_bridge.can.status import STATUS_FRAME_ID, ControllerStatus, decode_status
from firmware_bridge.config import VehicleConfig
from firmware_bridge.kinematics import body_speeds, wheel_speeds
from hil.dut.drive_frames import OBSERVED_PROTOCOLS, DriveTraffic, drive_frames, plain_frame
from hil.dut.drive_frames import unsupported as observer_unsupported


@dataclass(frozen=True, slots=True)
class Observation:
    """One controller motion tick as seen on the bus; ``t_s`` is the timestamp of its
    first velocity command frame."""

    t_s: float
    left_radps: float
    right_radps: float
    v_cmd_mps: float
    omega_cmd_radps: float
    frames_left: int
    frames_right: int
    status: ControllerStatus | None
    left_meas_radps: float
    right_meas_radps: float
    status_fresh: bool = False   # the status frame was sent in this very tick
    #: s from the tick's first velocity command frame to its last (0 for one frame)
    spread_s: float = 0.0


class BusObserver:
    """Feed every frame of the bus in order (:meth:`on_frame`), then :meth:`finish`;
    take :attr:`ticks`.

    Frames are grouped into ticks by their timestamps: a velocity command more than
    ``tick_gap_s`` after the open tick's first one starts a new tick (default half a
    motion period; the controller sends one tick's frames back to back). The
    status frame, sent right after the tick's commands, belongs to the open tick
    when it is within ``tick_gap_s`` of it (``status_fresh``). Frames not of this
    vehicle (other ids, wrong lengths, error frames) are counted in
    :attr:`ignored`, never raised on; the controller's ADC debug frames (off by default)
    in :attr:`adc_debug_frames`.

    ``split_on_repeat`` (process mode): a second velocity command to the same drive
    also starts a new tick. Between processes a tick that started late and the
    next one on time can reach the bus less than ``tick_gap_s`` apart; the
    controller sends one command per drive per tick, so a repeat is the next tick.
    (Then a duplicated command cannot be told from such a pair; a missing one still
    shows as a tick with 0 frames to that drive.) And a command to the drive the
    open tick lacks joins that tick however late it comes: the program was stalled
    between the tick's two sends (its process descheduled), and the tick's
    :attr:`Observation.spread_s` says how long; a split there would show a command
    sent late as one missing (``cycle.send_spread`` judges the spread); the status
    frame then belongs to the tick when within ``tick_gap_s`` of its last command.

    ``status_rows`` (process mode): a status frame outside any tick (the controller
    sends no commands: drives IDLE after a stop, or before start-up) is a row of its
    own, with 0 command frames and v/ω from the status frame (1 mm/s resolution),
    unless a velocity command follows it within ``tick_gap_s``: then it is that tick's
    (``status_fresh``). A program that was late by a few periods runs its overdue
    status task before the next motion tick, so the status frame comes first; as a row
    of its own it would be a tick without commands while the controller drives.

    Raises:
        ConfigError: no decoder reads the vehicle's drive protocol
            (:func:`observer_unsupported`).
    """

    def __init__(self, vehicle: VehicleConfig, tick_gap_s: float | None = None, *,
                 split_on_repeat: bool = False, status_rows: bool = False) -> None:
        self._drives = dec = drive_frames(vehicle)
        self._geometry = vehicle.geometry
        self._gap = 0.5 / vehicle.motion.rate_hz if tick_gap_s is None else tick_gap_s
        self._split = split_on_repeat
        self._status_rows = status_rows
        self._vel_ids = dec.command_ids
        self._enc_ids = dec.measured_ids
        self.status: ControllerStatus | None = None
        self.status_frames = 0
        #: the controller's ADC debug frames (``Qolo_AdcDebug``): its own, not unknown
        self.adc_debug_frames = 0
        self.ignored = 0
        self.ticks: list[Observation] = []
        self._cmd = [0.0, 0.0]
        self._count = [0, 0]
        self._meas = [0.0, 0.0]
        self._open_t: float | None = None
        self._last_t = 0.0   # the open tick's last velocity command frame (s)
        self._fresh = False
        #: a status frame outside any tick, kept until it is known whether a velocity
        #: command follows within the gap (then it is that tick's) or not (a row)
        self._pending: Observation | None = None

    def on_frame(self, msg: can.Message) -> None:
        """One frame (its timestamp in seconds, run time or receive time)."""
        aid, t = msg.arbitration_id, msg.timestamp
        if not plain_frame(msg):
            self.ignored += 1
            return
        if aid == STATUS_FRAME_ID and msg.dlc == 8:
            self.status_frames += 1
            if self._open_t is not None and t - (self._last_t if self._split
                                                 else self._open_t) > self._gap:
                self._close()
            self.status = st = decode_status(msg.data)
            self._fresh = self._open_t is not None
            if self._status_rows and self._open_t is None:
                self._flush_pending()
                wl, wr = wheel_speeds(st.v_cmd_mps, st.omega_cmd_radps, self._geometry)
                self._pending = Observation(t, wl, wr, st.v_cmd_mps, st.omega_cmd_radps, 0, 0,
                                            st, self._meas[0], self._meas[1], True)
                self._fresh = False
            return
        if aid == ADC_DEBUG_FRAME_ID:
            self.adc_debug_frames += 1
            return
        side = self._vel_ids.get(aid)
        if side is not None:
            cmd = self._drives.command_radps(side, msg.data)
            if cmd is None:
                self.ignored += 1
                return
            if self._open_t is not None and (
                    self._count[side] if self._split else t - self._open_t > self._gap):
                self._close()
            if self._open_t is None:
                if self._pending is not None and t - self._pending.t_s <= self._gap:
                    self._pending = None   # the status frame went out first: this tick's
                    self._fresh = True
                self._flush_pending()
                self._open_t = t
            self._last_t = t
            self._cmd[side] = cmd
            self._count[side] += 1
            return
        side = self._enc_ids.get(aid)
        if side is not None:
            meas = self._drives.measured_radps(side, msg.data)
            if meas is not None:
                self._meas[side] = meas
                return
        self.ignored += 1

    def finish(self) -> list[Observation]:
        """Close the open tick; the ticks observed."""
        if self._open_t is not None:
            self._close()
        self._flush_pending()
        return self.ticks

    def _flush_pending(self) -> None:
        """The status frame kept outside any tick becomes a row of its own."""
        if self._pending is not None:
            self.ticks.append(self._pending)
            self._pending = None

    def _close(self) -> None:
        assert self._open_t is not None
        left, right = self._cmd
        v, w = body_speeds(left, right, self._geometry)
        self.ticks.append(Observation(self._open_t, left, right, v, w, self._count[0],
                                      self._count[1], self.status, self._meas[0],
                                      self._meas[1], self._fresh, self._last_t - self._open_t))
        self._count = [0, 0]
        self._open_t = None
        self._fresh = False


def drive_traffic(frames: list[can.Message], vehicle: VehicleConfig,
                  t0: float) -> dict[str, DriveTraffic]:
    """Per side (``left``, ``right``): the drive's traffic among ``frames`` (receive
    timestamps; ``t0`` is run time 0), decoded by the vehicle's drive protocol
    (:meth:`hil.dut.drive_frames.DriveFrames.traffic`). A frame that does not decode is
    left out (never raised on).

    Raises:
        ConfigError: no decoder reads the vehicle's drive protocol, or its traffic is
            not one the bench's per-drive checks read.
    """
    return drive_frames(vehicle).traffic(frames, t0)


__all__ = ["OBSERVED_PROTOCOLS", "BusObserver", "DriveTraffic", "Observation", "drive_traffic",
           "observer_unsupported"]
