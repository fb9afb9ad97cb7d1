"""An LED or buzzer on one GPIO line for the calibration prompts (``calibration_session.prompt_gpio``).

On for ``pulse_s`` at each new step (each sweep segment too), on for good once the
profile is written, off when the session fails. Driven from the program's loop
(:meth:`PromptLight.update`, no sleeping); the line through ``gpiod`` (the
``vehicle`` extra), opened only when the vehicle file names one.
"""

from __future__ import annotations

import logging
from typing import Any

from firmware_bridge.can.prompt import CalStep, Prompt
from firmware_bridge.clock import NS_PER_S
from firmware_bridge.config import PromptGpioConfig
from firmware_bridge.errors import AdcError

log = logging.getLogger("qolo.controller")


class PromptLight:
    """One output line following the prompts.

    Args:
        cfg: the line (chip, line, polarity, pulse length).
        request: an open ``gpiod`` line request (tests give a fake); None opens ``cfg``'s.

    Raises:
        AdcError: ``gpiod`` is missing or the line cannot be requested.
    """

    def __init__(self, cfg: PromptGpioConfig, request: Any = None) -> None:
        self.cfg = cfg
        self._pulse_ns = round(cfg.pulse_s * NS_PER_S)
        self._req = request if request is not None else _request(cfg)
        self._off_at: int | None = None
        self._key: tuple[int, int] | None = None
        self.on = False
        self._set(False)

    def _set(self, on: bool) -> None:
        self.on = on
        self._req.set_value(self.cfg.line, int(on if self.cfg.active_high else not on))

    def update(self, t_ns: int, p: Prompt) -> None:
        """Follow prompt ``p`` at run time ``t_ns``."""
        key = (int(p.step), p.segment)
        if key != self._key:
            self._key = key
            if p.step is CalStep.DONE:
                self._set(True)
                self._off_at = None
                return
            if p.step is CalStep.FAILED:
                self._set(False)
                self._off_at = None
                return
            self._set(True)
            self._off_at = t_ns + self._pulse_ns
        elif self._off_at is not None and t_ns >= self._off_at:
            self._set(False)
            self._off_at = None

    def close(self) -> None:
        """Release the line (left as it is: on after a success)."""
        release = getattr(self._req, "release", None)
        if release is not None:
            release()


def _request(cfg: PromptGpioConfig) -> Any:
    try:
        import gpiod
        from gpiod.line import Direction, Value
    except ImportError as err:
        raise AdcError("calibration_session.prompt_gpio: the gpiod package is not installed "
                       "(pip install 'qolo-hil[vehicle]')") from err
    try:
        req = gpiod.request_lines(cfg.chip, consumer="qolo-controller calibrate", config={
            cfg.line: gpiod.LineSettings(direction=Direction.OUTPUT)})
    except OSError as err:
        raise AdcError(f"calibration_session.prompt_gpio: cannot request {cfg.chip} line "
                       f"{cfg.line}: {err}") from err

    class _Req:
        def set_value(self, line: int, level: int) -> None:
            req.set_value(line, Value.ACTIVE if level else Value.INACTIVE)

        def release(self) -> None:
            req.release()
    log.info("calibration prompts on %s line %d", cfg.chip, cfg.line)
    return _Req()


__all__ = ["PromptLight"]
