"""A closed-loop rider that follows the guided calibration's prompts.

:class:`PromptedRider` reads the ``Qolo_Prompt`` frames the program sends
(:mod:`firmware_bridge.can.prompt`) and answers each prompt as a rider would: relaxed
(no press) until and during the neutral recording, then in each sweep segment the
posture asked for at full press, its COP from the β it believes in (the vehicle's
nominal profile's, as the synthetic sweep of ``calibrate:`` scenarios does). Its
samples come from the same contact model (:class:`hil.riders.contact.RiderModel`)
and go to the controller through the injection port. It reacts to what it read:
a prompt changes its posture at the next sample it sends.
"""

from __future__ import annotations

import can
import numpy as np

from firmware_bridge.can.prompt import (
    NO_POSTURE,
    PROMPT_DLC,
    PROMPT_FRAME_ID,
    CalStep,
    Prompt,
    decode_prompt,
)
from firmware_bridge.config import RiderProfile, VehicleConfig
from hil.riders.contact import RiderModel, RiderSpec, load_rider, posture_cop

#: firmware_bridge.calibration.POSTURES (spin-CW ... spin-CCW) as the rider model names them
POSTURE_NAMES = ("spin_right", "turn_right", "forward", "turn_left", "spin_left")


class PromptedRider:
    """Answers the calibration prompts with raw ADC samples.

    Args:
        vehicle: the vehicle (channels, contact geometry).
        believed: the profile whose β the rider aims its postures at (the nominal one).
        rider: a rider name (``nominal``, ``p1``..``p8``) or spec.
        rng: its noise.
    """

    def __init__(self, vehicle: VehicleConfig, believed: RiderProfile,
                 rider: str | RiderSpec, rng: np.random.Generator) -> None:
        spec = rider if isinstance(rider, RiderSpec) else load_rider(rider)
        self.model = RiderModel(vehicle, spec, rng, p_max=believed.p_max)
        self._cop = [posture_cop(p, believed.beta) for p in POSTURE_NAMES]
        self.prompt = Prompt(CalStep.NONE)
        self.seen: list[Prompt] = []
        self.steps: list[CalStep] = []

    def on_frame(self, msg: can.Message) -> None:
        """A frame from the bus: a prompt frame changes what the rider does."""
        if msg.arbitration_id != PROMPT_FRAME_ID or len(msg.data) != PROMPT_DLC:
            return
        try:
            p = decode_prompt(msg.data)
        except ValueError:
            return
        if (p.step, p.segment) != (self.prompt.step, self.prompt.segment):
            self.seen.append(p)
            if not self.steps or self.steps[-1] is not p.step:
                self.steps.append(p.step)
        self.prompt = p

    def sample(self) -> list[float]:
        """The raw channels now, for the prompt last read (ADC units)."""
        p = self.prompt
        if p.step is CalStep.SWEEP and p.posture != NO_POSTURE:
            cop, pressure = self._cop[p.posture], 1.0
        else:
            cop, pressure = 0.0, 0.0
        one = np.array([cop]), np.array([pressure]), np.zeros(1), np.zeros(1)
        return [float(x) for x in np.asarray(self.model.channels(*one))[0]]

    @property
    def finished(self) -> bool:
        return self.prompt.step in (CalStep.DONE, CalStep.FAILED)


__all__ = ["POSTURE_NAMES", "PromptedRider"]
