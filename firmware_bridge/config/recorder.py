"""The vehicle file's ``recorder:`` and ``calibration_session:`` sections.

``recorder:`` bounds the flight recorder (:mod:`firmware_bridge.recorder`): where it
writes, how large and how old one file may grow before the next one starts, and the
disk budget of all of them (the oldest files go first). ``calibration_session:`` is
the guided calibration on the vehicle (``qolo-controller calibrate``): how long each
step lasts and an optional GPIO line (LED or buzzer) that signals each prompt.
Both sections are optional; their defaults are the shipped vehicles' values.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from firmware_bridge.bounds import MAX_TIMEOUT_S, NonNegTimeout, Timeout
from firmware_bridge.config.strict import Strict

#: the largest single recording file and disk budget the format allows, bytes (1 TiB)
MAX_RECORDER_BYTES = 1 << 40
#: the smallest file size bound, bytes (one chunk and the file's own records must fit)
MIN_FILE_BYTES = 1 << 20
Bytes = Annotated[int, Field(ge=MIN_FILE_BYTES, le=MAX_RECORDER_BYTES)]


class RecorderConfig(Strict):
    """The flight recorder's bounds (docs/recorder.md).

    Attributes:
        enabled: record every run of ``qolo-controller`` (``--no-record`` turns it off).
        directory: where the MCAP files go (``--record-dir`` overrides it); created.
        max_file_bytes: a file is closed and the next begun at this size, bytes.
        max_file_age_s: ... or when it is this old, s.
        disk_budget_bytes: all recordings in ``directory`` together; beyond it the
            oldest files are deleted (a full disk deletes the oldest too).
        queue_records: the ring of shared memory between the control thread and the
            writer process holds this many records of 64 bytes (its size: the next
            power of two); when full, records are dropped and counted (never waited for).
        chunk_bytes: uncompressed MCAP chunk size, bytes.
        flush_period_s: a chunk is finished and written at least this often, s: a
            crash or power cut loses at most the last this many seconds.
        fsync: ``fsync`` each written chunk (a power cut keeps what was written).
        compression: of each chunk.
        odometry_rate_hz: ``nav_msgs/Odometry`` from the drive feedback at this rate.
        start_timeout_s: at the program's start, how long its loop waits for the writer
            process to serve (its Python start-up); past it the loop starts anyway and
            the queue holds the records until the writer serves, s.
        close_timeout_s: at the program's end, how long it waits for the writer to take
            what is left and close its file, summary included; past it the writer is
            killed (its last chunk is lost), s. The program's own stop takes at most
            this long more than the controlled stop.
    """

    enabled: bool = True
    directory: str = Field(default="/var/lib/qolo/recordings", min_length=1, max_length=1000)
    max_file_bytes: Bytes = 64 << 20
    max_file_age_s: Timeout = 600.0
    disk_budget_bytes: Bytes = 2 << 30
    queue_records: Annotated[int, Field(ge=1024, le=1 << 22)] = 1 << 16
    chunk_bytes: Annotated[int, Field(ge=4096, le=64 << 20)] = 256 << 10
    flush_period_s: Annotated[float, Field(gt=0, le=60.0, allow_inf_nan=False)] = 1.0
    fsync: bool = True
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    odometry_rate_hz: Annotated[int, Field(ge=1, le=1000)] = 50
    start_timeout_s: Timeout = 10.0
    close_timeout_s: Timeout = 10.0

    @model_validator(mode="after")
    def _bounds(self) -> RecorderConfig:
        if self.disk_budget_bytes < 2 * self.max_file_bytes:
            raise ValueError("disk_budget_bytes: must hold at least two files "
                             f"(2 x max_file_bytes = {2 * self.max_file_bytes})")
        if self.chunk_bytes >= self.max_file_bytes:
            raise ValueError("chunk_bytes: must be smaller than max_file_bytes")
        return self


class PromptGpioConfig(Strict):
    """One GPIO output line (an LED or a buzzer) that signals the calibration prompts:
    on for ``pulse_s`` at each new step, on for good when the session ends well."""

    chip: str = Field(min_length=1, max_length=200)      # e.g. /dev/gpiochip0
    line: Annotated[int, Field(ge=0, le=1023)]
    active_high: bool = True
    pulse_s: Annotated[float, Field(gt=0, le=10.0, allow_inf_nan=False)] = 0.3


class CalibrationSessionConfig(Strict):
    """The guided calibration on the vehicle (``qolo-controller calibrate``; docs/calibration.md).

    Attributes:
        settle_s: after the prompt to stand relaxed, before the neutral recording, s.
        neutral_s: the neutral recording, s (at least ``calibration.min_neutral_s``).
        segment_s: each of the ten sweep segments, s (at least ``calibration.min_segment_s``).
        step_off_s: every channel below its neutral mean by ``calibration.min_press_adc``
            this long during the sweep: the rider stepped off, the session ends.
        start_timeout_s: the drives must be up and the rider neutral within this, s.
        prompt_gpio: an LED or buzzer for the prompts, or none.
    """

    settle_s: NonNegTimeout = 2.0
    neutral_s: Timeout = 4.0
    segment_s: Timeout = 4.0
    step_off_s: Annotated[float, Field(gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)] = 1.5
    start_timeout_s: Timeout = 30.0
    prompt_gpio: PromptGpioConfig | None = None


__all__ = ["MAX_RECORDER_BYTES", "CalibrationSessionConfig", "PromptGpioConfig",
           "RecorderConfig"]
