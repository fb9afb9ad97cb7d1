"""The ODrive "CAN Simple" protocol (firmware 0.6) for the two wheel drives.

Node ids and wheel signs come from the vehicle file (``drive:``); velocities on
the wire are motor turns/s::

    motor_turns_s = wheel_radps * gear_ratio * wheel_sign / (2 pi)

(the same as ``kinematics.wheel_to_motor_turns_s``). Velocity control uses
``VELOCITY_CONTROL`` with ``PASSTHROUGH`` input: the controller already limits
acceleration (vehicle ``limits``), a drive-side ``VEL_RAMP`` would add a second,
unsynchronised ramp and lag to the emergency stop.

Direction filtering: frames with a host-to-drive command id of our nodes
(Set_Input_Vel, Set_Axis_State, Set_Controller_Mode, Clear_Errors, Estop, and
the Get_Encoder_Estimates RTR request) are our own echoed frames (udp_multicast
loops them back; ``receive_own_messages``) and are counted in ``rx_echo``; only
heartbeats and encoder estimates of our nodes update the feedback.

Hot path (500 Hz): two prebuilt frames whose 8-byte payload is rewritten in
place with a precompiled ``struct``; every python-can backend serialises (or
copies) a frame inside ``send``, so reusing the object is safe. Frames are
:class:`~firmware_bridge.can.frame.Frame` (a ``can.Message`` that is cheap to
deep-copy, as python-can's ``virtual`` bus does once per receiver).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

import can

from firmware_bridge.can import odrive_codec as oc
from firmware_bridge.can.bus import bus_state as _backend_state
from firmware_bridge.can.frame import Frame
from firmware_bridge.can.odrive_startup import OdriveStartupMixin
from firmware_bridge.can.protocol import (
    DriveFeedback,
    DriveProtocol,
    DriveSide,
    LinkCounters,
)
from firmware_bridge.config import DriveConfig, GeometryConfig
from firmware_bridge.errors import CanLinkError

_FF = struct.Struct("<ff")   # Set_Input_Vel / Get_Encoder_Estimates: two float32 LE
_HB = struct.Struct("<IB")   # Heartbeat: Axis_Error u32, Axis_State u8 (bytes 0..4)
_F32_MAX = 3.4028234663852886e38
_TWO_PI = 2.0 * math.pi
#: SocketCAN error-frame classes (linux/can/error.h)
_ERR_CRTL, _ERR_BUSOFF, _ERR_RESTARTED = 0x004, 0x040, 0x100
_CRTL_PASSIVE, _CRTL_ACTIVE = 0x10 | 0x20, 0x40
#: python-can has three states: PASSIVE stands for error-passive, ERROR for bus-off
_STATE_RANK = {can.BusState.ACTIVE: 0, can.BusState.PASSIVE: 1, can.BusState.ERROR: 2}
_ACTIVE = can.BusState.ACTIVE

FrameLog = Callable[[can.Message], None]


class OdriveCanSimple(OdriveStartupMixin, DriveProtocol):
    """Two ODrives (left, right) on one python-can bus.

    Args:
        bus: an open python-can bus (see :func:`firmware_bridge.can.bus.open_bus`).
        drive_cfg: node ids, wheel signs, start timeout (vehicle ``drive:``).
        geometry: gear ratio (vehicle ``geometry:``).
        log: called with every frame sent and received (e.g. a
            :class:`~firmware_bridge.can.log.CanLog`); frame timestamps are set to
            the run time ``now_ns / 1e9`` s before the call.
        max_frames_per_poll: bound on frames drained by one :meth:`poll`, so a
            flooding bus cannot stall the motion tick.
    """

    def __init__(self, bus: can.BusABC, drive_cfg: DriveConfig, geometry: GeometryConfig, *,
                 log: FrameLog | None = None, max_frames_per_poll: int = 4096) -> None:
        self._bus = bus
        self._log = log
        self._max_frames = max_frames_per_poll
        self.counters = LinkCounters()
        self._nodes = {DriveSide.LEFT: drive_cfg.node_ids.left,
                       DriveSide.RIGHT: drive_cfg.node_ids.right}
        signs = {DriveSide.LEFT: drive_cfg.wheel_signs.left,
                 DriveSide.RIGHT: drive_cfg.wheel_signs.right}
        #: motor turns/s per wheel rad/s, sign applied
        self._k = {s: geometry.gear_ratio * signs[s] / _TWO_PI for s in DriveSide}
        self._fb = {s: DriveFeedback(node_id=self._nodes[s]) for s in DriveSide}
        self._k_left, self._k_right = self._k[DriveSide.LEFT], self._k[DriveSide.RIGHT]
        self._vel_left = self._vel_frame(self._nodes[DriveSide.LEFT])
        self._vel_right = self._vel_frame(self._nodes[DriveSide.RIGHT])
        self._rx_heartbeat: dict[int, DriveFeedback] = {}
        self._rx_encoder: dict[int, tuple[DriveFeedback, float]] = {}
        self._tx_ids: set[int] = set()
        self._rtr_ids: set[int] = set()
        host_cmds = (oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE, oc.CMD_SET_CONTROLLER_MODE,
                     oc.CMD_CLEAR_ERRORS, oc.CMD_ESTOP)
        for s in DriveSide:
            nid, fb = self._nodes[s], self._fb[s]
            self._rx_heartbeat[oc.arbitration_id(nid, oc.CMD_HEARTBEAT)] = fb
            self._rx_encoder[oc.arbitration_id(nid, oc.CMD_GET_ENCODER_ESTIMATES)] = (
                fb, 1.0 / self._k[s])
            self._tx_ids.update(oc.arbitration_id(nid, c) for c in host_cmds)
            self._rtr_ids.add(oc.arbitration_id(nid, oc.CMD_GET_ENCODER_ESTIMATES))
        self._error_state = can.BusState.ACTIVE
        self._init_startup(drive_cfg.startup_timeout_s, drive_cfg.heartbeat_timeout_s,
                           drive_cfg.encoder_period_s)
        self.last_rx_error = ""

    # Introspection ------------------------------------------------------------
    def feedback(self, side: DriveSide) -> DriveFeedback:
        """The live feedback record of one drive (updated in place by :meth:`poll`)."""
        return self._fb[side]

    def node_id(self, side: DriveSide) -> int:
        return self._nodes[side]

    def motor_turns_s(self, side: DriveSide, wheel_radps: float) -> float:
        """The Set_Input_Vel value (motor turns/s) for a wheel speed (rad/s)."""
        return wheel_radps * self._k[side]

    def bus_state(self) -> can.BusState:
        """The worse of the backend's state and what received SocketCAN error
        frames reported: ``ACTIVE``; ``PASSIVE`` (error-passive); ``ERROR``
        (bus-off). Anything but ``ACTIVE`` is a fault for the controller."""
        backend = _backend_state(self._bus)
        if self._error_state is _ACTIVE:  # rank 0 is never worse: skip the enum hashing
            return backend
        if _STATE_RANK.get(self._error_state, 0) > _STATE_RANK.get(backend, 0):
            return self._error_state
        return backend

    # Transmit -----------------------------------------------------------------
    @staticmethod
    def _vel_frame(node_id: int) -> can.Message:
        return Frame(arbitration_id=oc.arbitration_id(node_id, oc.CMD_SET_INPUT_VEL),
                     is_extended_id=False, is_rx=False, data=bytearray(8))

    def _frame(self, side: DriveSide, body: oc.OdriveMessage) -> can.Message:
        cmd, payload = oc.encode(body)
        return Frame(arbitration_id=oc.arbitration_id(self._nodes[side], cmd),
                     is_extended_id=False, is_rx=False, data=payload)

    def _send(self, msgs: list[can.Message], now_ns: int, what: str) -> None:
        """Send a batch; try every frame, then raise for the first failure."""
        failed: tuple[can.Message, Exception] | None = None
        t_s = now_ns * 1e-9
        for msg in msgs:
            msg.timestamp = t_s
            try:
                self._bus.send(msg)
            except (can.CanError, OSError) as err:
                self.counters.tx_errors += 1
                if failed is None:
                    failed = (msg, err)
                continue
            self.counters.tx_frames += 1
            if self._log is not None:
                self._log(msg)
        if failed is not None:
            bad, cause = failed
            node = bad.arbitration_id >> oc.NODE_SHIFT
            raise CanLinkError(f"CAN send of {what} to node {node} (id 0x{bad.arbitration_id:03X})"
                               f" failed: {' '.join(str(cause).split())}") from cause

    def command(self, left_wheel_radps: float, right_wheel_radps: float, now_ns: int) -> None:
        """Send both Set_Input_Vel frames (wheel rad/s → motor turns/s) as one batch.

        Raises:
            ValueError: a setpoint is NaN, infinite or beyond float32.
            CanLinkError: a frame could not be sent (both are attempted).
        """
        tl = left_wheel_radps * self._k_left
        tr = right_wheel_radps * self._k_right
        if not (-_F32_MAX <= tl <= _F32_MAX and -_F32_MAX <= tr <= _F32_MAX):
            raise ValueError(f"wheel setpoints not representable: left {left_wheel_radps!r}, "
                             f"right {right_wheel_radps!r} rad/s")
        ml, mr = self._vel_left, self._vel_right
        _FF.pack_into(ml.data, 0, tl, 0.0)
        _FF.pack_into(mr.data, 0, tr, 0.0)
        t_s = now_ns * 1e-9
        ml.timestamp = t_s
        mr.timestamp = t_s
        send, c, log = self._bus.send, self.counters, self._log
        err_l: Exception | None = None
        err_r: Exception | None = None
        try:
            send(ml)
        except (can.CanError, OSError) as err:
            err_l = err
        else:
            c.tx_frames += 1
            if log is not None:
                log(ml)
        try:
            send(mr)
        except (can.CanError, OSError) as err:
            err_r = err
        else:
            c.tx_frames += 1
            if log is not None:
                log(mr)
        if err_l is not None or err_r is not None:
            self._raise_vel_failure(err_l, err_r)

    def _raise_vel_failure(self, err_l: Exception | None, err_r: Exception | None) -> None:
        self.counters.tx_errors += (err_l is not None) + (err_r is not None)
        side = DriveSide.LEFT if err_l is not None else DriveSide.RIGHT
        err = err_l if err_l is not None else err_r
        raise CanLinkError(f"CAN send of Set_Input_Vel to drive {side} (node {self._nodes[side]})"
                           f" failed: {' '.join(str(err).split())}") from err

    def request_encoder(self, side: DriveSide, now_ns: int) -> None:
        """Ask one drive for its encoder estimates now (an RTR frame, DLC 8).

        Raises:
            CanLinkError: the frame could not be sent.
        """
        rtr = Frame(arbitration_id=oc.arbitration_id(self._nodes[side],
                                                     oc.CMD_GET_ENCODER_ESTIMATES),
                    is_extended_id=False, is_remote_frame=True, is_rx=False,
                    dlc=oc.DLC[oc.CMD_GET_ENCODER_ESTIMATES])
        self._send([rtr], now_ns, "Get_Encoder_Estimates RTR")

    def clear_errors(self, now_ns: int) -> None:
        """Clear_Errors to both drives. Raises CanLinkError."""
        self._send([self._frame(s, oc.ClearErrors()) for s in DriveSide], now_ns, "Clear_Errors")

    def estop(self, now_ns: int) -> None:
        """Estop to both drives (they latch ESTOP_REQUESTED). Raises CanLinkError."""
        self.reset_startup()
        self._send([self._frame(s, oc.Estop()) for s in DriveSide], now_ns, "Estop")

    def stop(self, now_ns: int) -> None:
        """Zero velocity, then IDLE, on both drives; a later startup_step starts afresh.

        Raises:
            CanLinkError: a frame could not be sent (all four are attempted).
        """
        self.reset_startup()
        frames = [self._frame(s, oc.SetInputVel(0.0)) for s in DriveSide]
        frames += [self._frame(s, oc.SetAxisState(oc.AxisState.IDLE)) for s in DriveSide]
        self._send(frames, now_ns, "stop")

    # Receive ------------------------------------------------------------------
    def poll(self, now_ns: int) -> None:
        """Drain received frames (``recv(timeout=0)`` until None, at most
        ``max_frames_per_poll``) and update the feedback with time ``now_ns``.

        Never raises for anything received: unknown ids, wrong lengths, error,
        remote and echoed frames are counted; a failing ``recv`` (undecodable
        datagram, closed bus) is counted in ``rx_recv_errors`` and ends the poll.
        """
        recv, log, handle = self._bus.recv, self._log, self.handle_frame
        for _ in range(self._max_frames):
            try:
                msg = recv(0.0)
            except Exception as err:  # noqa: BLE001 - any backend failure is counted
                self.counters.rx_recv_errors += 1
                self.last_rx_error = f"{type(err).__name__}: {err}"
                return
            if msg is None:
                return
            if log is not None:
                msg.timestamp = now_ns * 1e-9
                log(msg)
            handle(msg, now_ns)

    def handle_frame(self, msg: can.Message, now_ns: int) -> None:
        """Classify one received frame, update the feedback, count it; never raises."""
        c = self.counters
        c.rx_frames += 1
        if msg.is_error_frame:
            c.rx_error_frames += 1
            self._note_error_frame(msg)
            return
        aid = msg.arbitration_id
        if msg.is_extended_id or msg.is_fd:
            c.rx_unknown += 1
            return
        if msg.is_remote_frame:
            if aid in self._rtr_ids:
                c.rx_echo += 1
            else:
                c.rx_remote += 1
            return
        enc = self._rx_encoder.get(aid)
        if enc is not None:
            data = msg.data
            if len(data) != 8:
                c.rx_bad_length += 1
                return
            vel = _FF.unpack_from(data)[1]
            if not -_F32_MAX <= vel <= _F32_MAX:
                c.rx_bad_value += 1
                return
            fb, wheel_per_turn = enc
            fb.wheel_radps = vel * wheel_per_turn
            fb.encoder_t_ns = now_ns
            c.rx_encoder += 1
            return
        fb_hb = self._rx_heartbeat.get(aid)
        if fb_hb is not None:
            data = msg.data
            if len(data) != 8:
                c.rx_bad_length += 1
                return
            fb_hb.axis_error, fb_hb.axis_state = _HB.unpack_from(data)
            fb_hb.heartbeat_t_ns = now_ns
            c.rx_heartbeat += 1
            return
        if aid in self._tx_ids:
            c.rx_echo += 1
        else:
            c.rx_unknown += 1

    def _note_error_frame(self, msg: can.Message) -> None:
        """Track controller state from SocketCAN error frames (class in the id)."""
        cls = msg.arbitration_id
        data = msg.data
        if cls & _ERR_BUSOFF:
            self._error_state = can.BusState.ERROR
        elif cls & _ERR_RESTARTED:
            self._error_state = can.BusState.ACTIVE
        elif cls & _ERR_CRTL and len(data) > 1:
            if data[1] & _CRTL_PASSIVE:
                self._error_state = can.BusState.PASSIVE
            elif data[1] & _CRTL_ACTIVE:
                self._error_state = can.BusState.ACTIVE


__all__ = ["FrameLog", "OdriveCanSimple"]
