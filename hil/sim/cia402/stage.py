"""The simulated CiA 402 drive's power stage: its state, the velocity it follows in
Operation enabled, how it stops in every other state, and the statusword's
mode-specific bits (no clock: times are arguments).

How the drive stops is the option codes' (CiA 402-2; docs/cia402.md):

- 605Ah quick stop (transition 11): 0 disable drive function (at once Switch on
  disabled, the motor coasts), 1..4 ramp to standstill then Switch on disabled
  (transition 12), 5..8 ramp and stay in Quick stop active (transition 16 back);
- 605Bh shutdown (8) and 605Ch disable operation (5): 0 disable drive function
  (coast), 1 slow down with the ramp, then disable;
- 605Eh fault reaction (13): 0 disable drive function (Fault reaction active →
  Fault at once, the motor coasts), 1..4 ramp to standstill in Fault reaction
  active, then Fault (14).

A ramp is the drive's first-order velocity loop towards 0 under its acceleration
limit (:class:`~hil.sim.params.SimDriveParams`); coasting is the slower coast time
constant. In Operation enabled the drive follows the target velocity 60FFh only in a
velocity mode (profile velocity 3, cyclic synchronous velocity 9) and without the
halt bit (controlword bit 8); otherwise it ramps to standstill there too.

Statusword bit 10 (target reached) and bit 12: in profile velocity, bit 10 is set in
Operation enabled while |actual - target| <= the velocity window 606Dh for 606Eh ms
(with halt: while at standstill), and in Quick stop active (605Ah 5..8) once
halted; bit 12 ("speed = 0") while |actual| <= the velocity threshold 606Fh for
6070h ms. In cyclic synchronous velocity bit 12 ("target velocity ignored" when 0)
is set while Operation enabled follows the target unlimited; bit 10 is not defined
for that mode and stays 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.can.cia402 import frames as f
from hil.sim.cia402.power import CW_HALT, Command, statusword, transition
from hil.sim.params import SimDriveParams

PS = f.PowerState
PROFILE_VELOCITY, CYCLIC_SYNC_VELOCITY = 3, 9
_VELOCITY_MODES = (PROFILE_VELOCITY, CYCLIC_SYNC_VELOCITY)
#: option code objects → :class:`Options` field
OPTION_OBJECTS = {0x605A: "quick_stop", 0x605B: "shutdown", 0x605C: "disable_operation",
                  0x605E: "fault_reaction", 0x6007: "abort_connection",
                  0x606D: "velocity_window", 0x606E: "window_time_ms",
                  0x606F: "velocity_threshold", 0x6070: "threshold_time_ms"}
_CW = {Command.DISABLE_VOLTAGE: 0x0000, Command.QUICK_STOP: 0x0002}


@dataclass(slots=True)
class Options:
    """The option codes and windows the drive follows (the EDS's defaults; these
    values where an EDS lacks the object)."""

    quick_stop: int = 2            # 605Ah
    shutdown: int = 0              # 605Bh
    disable_operation: int = 0     # 605Ch
    fault_reaction: int = 0        # 605Eh
    abort_connection: int = 3      # 6007h: 0 none, 1 fault, 2 disable voltage, 3 quick stop
    velocity_window: int = 10      # 606Dh, velocity units
    window_time_ms: int = 0        # 606Eh
    velocity_threshold: int = 10   # 606Fh, velocity units
    threshold_time_ms: int = 0     # 6070h


class PowerStage:
    """The power state machine and the velocity the motor turns at.

    Args:
        params: the drive's dynamics.
        u_per_turn_s: drive velocity units per motor turn/s.
        vel_limit_u: the largest target followed, drive velocity units.
    """

    __slots__ = (
        "_coast_tc",
        "_since_thr",
        "_since_win",
        "_standstill_u",
        "_tc",
        "_u",
        "accel_u",
        "controlword",
        "mode",
        "options",
        "ramp",
        "state",
        "target_cmd",
        "target_u",
        "vel_limit_u",
        "velocity_u",
    )

    def __init__(self, params: SimDriveParams, u_per_turn_s: float, vel_limit_u: float) -> None:
        self._tc, self._coast_tc = params.time_constant_s, params.coast_time_constant_s
        self._u = u_per_turn_s
        self.accel_u = params.accel_limit_turns_s2 * u_per_turn_s
        self._standstill_u = 1e-3 * u_per_turn_s
        self.vel_limit_u = vel_limit_u
        self.options = Options()
        self.velocity_u = 0.0
        self.reset()

    def reset(self) -> None:
        """The application's power-on state (Switch on disabled: transitions 0 and 1),
        the motor still turning as it was (it coasts)."""
        self.state = PS.SWITCH_ON_DISABLED
        self.controlword = 0
        self.target_cmd = 0          # 60FFh as written
        self.target_u = 0            # ... limited to the drive's speed
        self.mode = 0                # 6061h
        self.ramp = False            # ramping to standstill after transition 5 or 8
        self._since_win: int | None = None
        self._since_thr: int | None = None

    @property
    def following(self) -> bool:
        """Operation enabled in a velocity mode without halt: the target is followed."""
        return (self.state is PS.OPERATION_ENABLED and self.mode in _VELOCITY_MODES
                and not self.controlword & CW_HALT)

    def set_target(self, target: int) -> None:
        """60FFh (drive velocity units)."""
        self.target_cmd = target
        lim = self.vel_limit_u
        self.target_u = int(max(-lim, min(lim, target)))

    def command(self, cw: int, *, stay_disabled: bool = False) -> tuple[int, ...]:
        """A controlword outside Fault: the transitions taken (the drive keeps it as 6040h)."""
        self.controlword = cw
        return self.local(cw, stay_disabled=stay_disabled)

    def local(self, cw: int, *, stay_disabled: bool = False) -> tuple[int, ...]:
        """A command from the drive itself (6007h's connection abort): the transitions
        taken; 6040h is not changed."""
        o = self.options
        self.state, taken = transition(self.state, cw, quick_stop_option=o.quick_stop,
                                       stay_disabled=stay_disabled)
        if taken == (11,) and o.quick_stop == 0:
            self.state = PS.SWITCH_ON_DISABLED     # disable drive function: 12 at once
        elif taken == (8,):
            self.ramp = o.shutdown == 1
        elif taken == (5,):
            self.ramp = o.disable_operation == 1
        elif taken:
            self.ramp = False
        return taken

    def local_command(self, cmd: Command) -> tuple[int, ...]:
        """Disable voltage or quick stop from the drive itself."""
        return self.local(_CW[cmd])

    def fault(self) -> None:
        """Transition 13: Fault reaction active (then Fault, :meth:`integrate`)."""
        if self.state is not PS.FAULT:
            self.state = PS.FAULT_REACTION_ACTIVE
            self.ramp = False
            if self.options.fault_reaction == 0:
                self.state = PS.FAULT              # disable drive function: 14 at once

    def integrate(self, dt: float) -> None:
        """Advance the motor by ``dt`` s; the automatic transitions 12 and 14."""
        v, state = self.velocity_u, self.state
        if self.following:
            dv = (self.target_u - v) * -math.expm1(-dt / self._tc)
        elif (state is PS.OPERATION_ENABLED or state is PS.QUICK_STOP_ACTIVE or self.ramp
              or state is PS.FAULT_REACTION_ACTIVE):
            dv = -v * -math.expm1(-dt / self._tc)
        else:
            dv = -v * -math.expm1(-dt / self._coast_tc)
        m = self.accel_u * dt
        v += max(-m, min(m, dv))
        self.velocity_u = v
        if abs(v) < self._standstill_u:
            if state is PS.QUICK_STOP_ACTIVE and self.options.quick_stop <= 4:
                self.state = PS.SWITCH_ON_DISABLED        # 12: quick stop completed
            elif state is PS.FAULT_REACTION_ACTIVE:
                self.state = PS.FAULT                     # 14: fault reaction completed
            self.ramp = False

    def update_windows(self, now_ns: int) -> None:
        """Track since when the velocity is in its window and below its threshold."""
        v, o = self.velocity_u, self.options
        in_win = abs(v - self.target_u) <= o.velocity_window
        self._since_win = (self._since_win if self._since_win is not None else now_ns
                           ) if in_win else None
        below = abs(v) <= o.velocity_threshold
        self._since_thr = (self._since_thr if self._since_thr is not None else now_ns
                           ) if below else None

    def statusword(self, now_ns: int) -> int:
        """6041h now (windows as of the last :meth:`update_windows`)."""
        state, o = self.state, self.options
        reached = b12 = False
        if self.mode == PROFILE_VELOCITY:
            still = self._since_thr is not None and (
                now_ns - self._since_thr >= o.threshold_time_ms * 1_000_000)
            b12 = still
            if state is PS.OPERATION_ENABLED:
                reached = (abs(self.velocity_u) < self._standstill_u
                           if self.controlword & CW_HALT else self._since_win is not None
                           and now_ns - self._since_win >= o.window_time_ms * 1_000_000)
            elif state is PS.QUICK_STOP_ACTIVE and o.quick_stop >= 5:
                reached = abs(self.velocity_u) < self._standstill_u
        elif self.mode == CYCLIC_SYNC_VELOCITY:
            b12 = self.following and self.target_u == self.target_cmd
        return statusword(state, target_reached=reached, oms_12=b12)


__all__ = ["CYCLIC_SYNC_VELOCITY", "OPTION_OBJECTS", "PROFILE_VELOCITY", "Options",
           "PowerStage"]
