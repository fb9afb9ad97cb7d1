"""Safety stage 6: the link watchdog and the fault latch (DESIGN.md section 4).

:class:`LinkWatchdog` turns what the CAN link knows (per drive: last heartbeat
and feedback times, axis error and state; plus send failures and the bus
state) into a fault cause, e.g. ``"drive left (node 0) heartbeat missing for
0.30 s"``. The controller reacts with a controlled stop at the emergency
deceleration and latches the fault in a :class:`FaultLatch`.

Latch rule (decided here): a latched fault clears only through
:meth:`FaultLatch.request_reset`, and a reset request is accepted only if, at
that tick, the rider is neutral (P < p_neutral) **and** no fault is active. A
refused request is forgotten, not kept pending: neutral seen later does not
clear the latch by itself; the reset must be asked for again while neutral.
After a clear the controller re-arms the start interlock, which then needs
neutral held for ``neutral_hold_s`` before anything moves.

Pure: time is an argument.
"""

from __future__ import annotations

from typing import Protocol

from firmware_bridge.can.odrive_codec import AxisState
from firmware_bridge.config import Cia402DriveConfig, DriveConfig, VehicleConfig
from firmware_bridge.safety.health import NS_PER_S, seconds_to_ns

#: The axis state a running drive must report, per ``drive.protocol``.
RUNNING_AXIS_STATE: dict[str, int] = {"odrive_can_simple": int(AxisState.CLOSED_LOOP_CONTROL),
                                      # CiA 402 maps its neutral feedback onto 1 = running
                                      # until the watchdog reads the neutral fields
                                      "cia402": 1}


class DriveLinkStatus(Protocol):
    """What the watchdog reads from one drive (``can.protocol.DriveFeedback`` fits)."""

    @property
    def heartbeat_t_ns(self) -> int | None: ...

    @property
    def encoder_t_ns(self) -> int | None: ...

    @property
    def axis_error(self) -> int: ...

    @property
    def axis_state(self) -> int: ...


class LinkWatchdog:
    """Checks heartbeat and feedback age, drive errors and the bus (timeouts from ``drive``).

    A drive is faulty when its newest heartbeat (or feedback) is older than
    ``heartbeat_timeout_s`` (``feedback_timeout_s``): age strictly greater than
    the bound. A drive that never sent one counts as last heard at
    :meth:`restart` time (construction: ``start_ns``).
    """

    __slots__ = ("_fb_ns", "_hb_ns", "_names", "_running_state", "_start_ns")

    def __init__(self, drive: DriveConfig | Cia402DriveConfig, start_ns: int = 0,
                 running_axis_state: int | None = None) -> None:
        """Args:
        drive: node ids and the timeouts (s) from the vehicle file.
        start_ns: when watching starts (after the drives came up), ns.
        running_axis_state: the axis state a running drive must report
            (default: the protocol's closed-loop state).
        """
        self._hb_ns = seconds_to_ns(drive.heartbeat_timeout_s)
        self._fb_ns = seconds_to_ns(drive.feedback_timeout_s)
        self._names = (f"drive left (node {drive.node_ids.left})",
                       f"drive right (node {drive.node_ids.right})")
        self._running_state = (RUNNING_AXIS_STATE[drive.protocol]
                               if running_axis_state is None else running_axis_state)
        self._start_ns = start_ns

    @classmethod
    def from_config(cls, vehicle: VehicleConfig, start_ns: int = 0) -> LinkWatchdog:
        """The watchdog for a vehicle file's ``drive`` section."""
        return cls(vehicle.drive, start_ns)

    def restart(self, t_ns: int) -> None:
        """Start watching again at ``t_ns`` (drives restarted)."""
        self._start_ns = t_ns

    def check(
        self,
        now_ns: int,
        left: DriveLinkStatus,
        right: DriveLinkStatus,
        *,
        send_failures: int = 0,
        bus_off: bool = False,
        error_passive: bool = False,
    ) -> str | None:
        """Check the link at ``now_ns``.

        Args:
            now_ns: the current time, ns.
            left, right: per-drive status (times in ns).
            send_failures: CAN sends that failed since the previous check.
            bus_off: the controller is bus-off.
            error_passive: the controller is error-passive (the bus is failing).

        Returns:
            None if healthy, else the first cause: bus-off, error-passive,
            send failure, then per drive (left first) heartbeat, feedback,
            axis error, axis state.
        """
        if bus_off:
            return "CAN bus-off"
        if error_passive:
            return "CAN bus error-passive"
        if send_failures > 0:
            return f"CAN send failed ({send_failures} since the last check)"
        # Fast path (every motion tick): both drives healthy, the same tests as
        # _drive() negated; any failure goes through _drive() for its cause text.
        start, hb_max, fb_max, running = (self._start_ns, self._hb_ns, self._fb_ns,
                                          self._running_state)
        hb, fb = left.heartbeat_t_ns, left.encoder_t_ns
        if (now_ns - (start if hb is None else hb) <= hb_max
                and now_ns - (start if fb is None else fb) <= fb_max
                and not left.axis_error and left.axis_state == running):
            hb, fb = right.heartbeat_t_ns, right.encoder_t_ns
            if (now_ns - (start if hb is None else hb) <= hb_max
                    and now_ns - (start if fb is None else fb) <= fb_max
                    and not right.axis_error and right.axis_state == running):
                return None
        return self._drive(now_ns, left, self._names[0]) or self._drive(
            now_ns, right, self._names[1])

    def _drive(self, now_ns: int, st: DriveLinkStatus, name: str) -> str | None:
        hb = st.heartbeat_t_ns
        age = now_ns - (self._start_ns if hb is None else hb)
        if age > self._hb_ns:
            return f"{name} heartbeat missing for {age / NS_PER_S:.2f} s"
        fb = st.encoder_t_ns
        age = now_ns - (self._start_ns if fb is None else fb)
        if age > self._fb_ns:
            return f"{name} feedback missing for {age / NS_PER_S:.2f} s"
        if st.axis_error:
            return f"{name} in error: axis_error 0x{st.axis_error:08X}"
        if st.axis_state != self._running_state:
            return (f"{name} not running: axis_state {st.axis_state} "
                    f"(expected {self._running_state})")
        return None


class FaultLatch:
    """Holds a fault until neutral plus an explicit reset (rule in the module doc)."""

    __slots__ = ("_cause", "_t_ns")

    def __init__(self) -> None:
        self._cause: str | None = None
        self._t_ns: int | None = None

    @property
    def latched(self) -> bool:
        """True while a fault is latched."""
        return self._cause is not None

    @property
    def cause(self) -> str | None:
        """The cause that latched the fault (the first one), or None."""
        return self._cause

    @property
    def t_ns(self) -> int | None:
        """When the fault latched, ns, or None."""
        return self._t_ns

    def trip(self, cause: str, t_ns: int) -> None:
        """Latch a fault at ``t_ns``; while latched, the first cause is kept."""
        if self._cause is None:
            self._cause = cause
            self._t_ns = t_ns

    def request_reset(self, t_ns: int, *, neutral: bool, fault_active: bool) -> bool:
        """Ask to clear the latch at ``t_ns``.

        Args:
            t_ns: the time of the request, ns.
            neutral: the rider is neutral now (P < p_neutral).
            fault_active: a fault condition is present now.

        Returns:
            True if the latch is clear after the call (cleared now, or was clear);
            False if the request was refused (not neutral, or a fault active).
        """
        if self._cause is None:
            return True
        if not neutral or fault_active:
            return False
        self._cause = None
        self._t_ns = None
        return True


__all__ = ["RUNNING_AXIS_STATE", "DriveLinkStatus", "FaultLatch", "LinkWatchdog"]
