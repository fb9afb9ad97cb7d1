"""What the bench can know of a controller from the bus alone (process mode's eyes).

When the controller runs as its own process (``qolo-controller``), the bench sees
it only through CAN frames: its status frame (``qolo_controller.dbc``) and its
Set_Input_Vel commands to the drives, beside the drives' own frames.
:class:`BusObserver` turns that frame stream into per-tick observations, one per
controller motion tick (a tick is the pair of Set_Input_Vel frames the controller
sends to the two drives, grouped by time). The controller sends its status
frame right after the tick's commands, so it belongs to that tick (``status_fresh``).

Observed on the bus (and how exactly):

* ``v_cmd_mps``, ``omega_cmd_radps``, ``wheel_*_cmd_radps``: from the
  Set_Input_Vel frames, every tick (float32 on the wire: equal to the
  controller's values to float32 precision);
* ``cmd_frames_left/right``: Set_Input_Vel frames per drive in the tick;
* ``state``, ``fault_latched`` (cause != NONE), ``fault_cause``,
  ``backward_gate``, ``intent_active``, ``cop``, ``pressure``: from the latest
  status frame, held between frames (``status.period_ns``, 20 ms by default;
  quantised to the DBC's scales);
* ``wheel_*_meas_radps``: from the drives' encoder estimates (latest).

Not on the bus, so the bench's own in process mode: the ADC channel values and
thumb pressures (the bench injects them), the plant's pose, and v_ref/ω_ref (the
controller's reference before limiting is not published).

The drives' frames are read as ODrive CAN Simple (:data:`OBSERVED_PROTOCOLS`); a
vehicle of another drive protocol is refused in one line
(:func:`observer_unsupported`), never observed as if it were an ODrive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can

from firmware_bridge.can.adc_debug import ADC_DEBUG_FRAME_ID
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.odrive.config import OdriveDriveConfig
from firmware_bridge.can.status import STATUS_FRAME_ID, ControllerStatus, decode_status
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from firmware_bridge.kinematics import body_speeds, wheel_speeds

TWO_PI = 2.0 * math.pi
#: the drive protocols whose frames this module reads
OBSERVED_PROTOCOLS = ("odrive_can_simple",)


def observer_unsupported(vehicle: VehicleConfig) -> str | None:
    """Why the bus observer (process mode's eyes) cannot observe ``vehicle``'s drives
    (one line naming the protocol and the mode), or None."""
    proto = vehicle.drive.protocol
    if proto in OBSERVED_PROTOCOLS:
        return None
    return (f"vehicle {vehicle.name}: drive.protocol {proto}: --dut process reads the "
            f"drives' frames as {', '.join(OBSERVED_PROTOCOLS)} only (its bus observer)")


def _refuse_unobserved(vehicle: VehicleConfig) -> None:
    why = observer_unsupported(vehicle)
    if why is not None:
        raise ConfigError("bus observer", "", why)


@dataclass(frozen=True, slots=True)
class Observation:
    """One controller motion tick as seen on the bus; ``t_s`` is the timestamp of its
    first Set_Input_Vel frame."""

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


class BusObserver:
    """Feed every frame of the bus in order (:meth:`on_frame`), then :meth:`finish`;
    take :attr:`ticks`.

    Frames are grouped into ticks by their timestamps: a Set_Input_Vel more than
    ``tick_gap_s`` after the open tick's first one starts a new tick (default half a
    motion period; the controller sends one tick's frames back to back). The
    status frame, sent right after the tick's commands, belongs to the open tick
    when it is within ``tick_gap_s`` of it (``status_fresh``). Frames not of this
    vehicle (other ids, wrong lengths, error frames) are counted in
    :attr:`ignored`, never raised on; the controller's ADC debug frames (off by default)
    in :attr:`adc_debug_frames`.

    ``split_on_repeat`` (process mode): a second Set_Input_Vel to the same drive
    also starts a new tick. Between processes a tick that started late and the
    next one on time can reach the bus less than ``tick_gap_s`` apart; the
    controller sends one command per drive per tick, so a repeat is the next tick.
    (Then a duplicated command cannot be told from such a pair; a missing one still
    shows as a tick with 0 frames to that drive.)

    ``status_rows`` (process mode): a status frame outside any tick (the controller
    sends no commands: drives IDLE after a stop, or before start-up) is a row of its
    own, with 0 command frames and v/ω from the status frame (1 mm/s resolution).
    """

    def __init__(self, vehicle: VehicleConfig, tick_gap_s: float | None = None, *,
                 split_on_repeat: bool = False, status_rows: bool = False) -> None:
        _refuse_unobserved(vehicle)
        d, g = vehicle.drive, vehicle.geometry
        self._geometry = g
        self._gap = 0.5 / vehicle.motion.rate_hz if tick_gap_s is None else tick_gap_s
        self._split = split_on_repeat
        self._status_rows = status_rows
        nodes = (d.node_ids.left, d.node_ids.right)
        self._k = (TWO_PI / (g.gear_ratio * d.wheel_signs.left),
                   TWO_PI / (g.gear_ratio * d.wheel_signs.right))
        self._vel_ids = {oc.arbitration_id(n, oc.CMD_SET_INPUT_VEL): i
                         for i, n in enumerate(nodes)}
        self._enc_ids = {oc.arbitration_id(n, oc.CMD_GET_ENCODER_ESTIMATES): i
                         for i, n in enumerate(nodes)}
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
        self._fresh = False

    def on_frame(self, msg: can.Message) -> None:
        """One frame (its timestamp in seconds, run time or receive time)."""
        aid, t = msg.arbitration_id, msg.timestamp
        if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            self.ignored += 1
            return
        if aid == STATUS_FRAME_ID and msg.dlc == 8:
            self.status_frames += 1
            if self._open_t is not None and t - self._open_t > self._gap:
                self._close()
            self.status = st = decode_status(msg.data)
            self._fresh = self._open_t is not None
            if self._status_rows and self._open_t is None:
                wl, wr = wheel_speeds(st.v_cmd_mps, st.omega_cmd_radps, self._geometry)
                self.ticks.append(Observation(t, wl, wr, st.v_cmd_mps, st.omega_cmd_radps, 0, 0,
                                              st, self._meas[0], self._meas[1], True))
                self._fresh = False
            return
        if aid == ADC_DEBUG_FRAME_ID:
            self.adc_debug_frames += 1
            return
        side = self._vel_ids.get(aid)
        if side is not None and msg.dlc == 8:
            if self._open_t is not None and (t - self._open_t > self._gap
                                             or (self._split and self._count[side])):
                self._close()
            if self._open_t is None:
                self._open_t = t
            vel, _ = oc.unpack_ff(bytes(msg.data))
            self._cmd[side] = vel * self._k[side]
            self._count[side] += 1
            return
        side = self._enc_ids.get(aid)
        if side is not None and msg.dlc == 8:
            _, vel = oc.unpack_ff(bytes(msg.data))
            self._meas[side] = vel * self._k[side]
            return
        self.ignored += 1

    def finish(self) -> list[Observation]:
        """Close the open tick; the ticks observed."""
        if self._open_t is not None:
            self._close()
        return self.ticks

    def _close(self) -> None:
        assert self._open_t is not None
        left, right = self._cmd
        v, w = body_speeds(left, right, self._geometry)
        self.ticks.append(Observation(self._open_t, left, right, v, w, self._count[0],
                                      self._count[1], self.status, self._meas[0],
                                      self._meas[1], self._fresh))
        self._count = [0, 0]
        self._open_t = None
        self._fresh = False


@dataclass
class DriveTraffic:
    """What went over the bus to and from one drive (ODrive CAN Simple), run times in s.

    ``heartbeats``: (t, axis state) of each Heartbeat; ``encoders``: t of each encoder
    estimate; ``commands``: (t, name, value) of each command the host sent the drive,
    ``("vel", turns/s)`` for Set_Input_Vel, ``("state", requested axis state)`` for
    Set_Axis_State. ``idle`` / ``closed_loop``: the generation's axis state codes.
    """

    node_id: int
    idle: int
    closed_loop: int
    heartbeats: list[tuple[float, int]]
    encoders: list[float]
    commands: list[tuple[float, str, float]]


def drive_traffic(frames: list[can.Message], vehicle: VehicleConfig,
                  t0: float) -> dict[str, DriveTraffic]:
    """Per side (``left``, ``right``): the drive's traffic among ``frames`` (receive
    timestamps; ``t0`` is run time 0), decoded for the vehicle's ODrive firmware
    generation. A frame that does not decode is left out (never raised on).

    Raises:
        ConfigError: the vehicle's drives are not ODrives (:func:`observer_unsupported`).
    """
    _refuse_unobserved(vehicle)
    d = vehicle.drive
    assert isinstance(d, OdriveDriveConfig)  # every other protocol is refused just above
    gen = oc.GENERATIONS[d.firmware]
    idle = int(gen.axis_state["IDLE"])  # type: ignore[misc]
    closed = int(gen.axis_state["CLOSED_LOOP_CONTROL"])  # type: ignore[misc]
    out = {side: DriveTraffic(node, idle, closed, [], [], [])
           for side, node in (("left", d.node_ids.left), ("right", d.node_ids.right))}
    by_node = {x.node_id: x for x in out.values()}
    for m in frames:
        if m.is_error_frame or m.is_extended_id or m.is_remote_frame:
            continue
        node, cmd = oc.split_id(m.arbitration_id)
        tr = by_node.get(node)
        if tr is None or cmd not in (oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES,
                                     oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE):
            continue
        t = m.timestamp - t0
        try:
            msg = gen.decode(cmd, bytes(m.data))
        except oc.FrameError:
            continue
        if isinstance(msg, oc.Heartbeat):
            tr.heartbeats.append((t, msg.axis_state))
        elif isinstance(msg, oc.EncoderEstimates):
            tr.encoders.append(t)
        elif isinstance(msg, oc.SetInputVel):
            tr.commands.append((t, "vel", msg.vel_turns_s))
        elif isinstance(msg, oc.SetAxisState):
            tr.commands.append((t, "state", float(msg.requested_state)))
    return out


__all__ = ["OBSERVED_PROTOCOLS", "BusObserver", "DriveTraffic", "Observation", "drive_traffic",
           "observer_unsupported"]
