"""Argument helpers shared by the ``hil`` subcommands."""

from __future__ import annotations

from pathlib import Path

from firmware_bridge.can.bus import parse_can_options
from firmware_bridge.errors import ConfigError

__all__ = ["make_output_dir", "parse_can_options"]


def make_output_dir(out: Path) -> Path:
    """Create the ``--out`` folder (and its parents).

    Raises:
        ConfigError: it exists as a file, or cannot be created.
    """
    if out.exists() and not out.is_dir():
        raise ConfigError(str(out), "--out", "exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(str(out), "--out", f"cannot create the output folder "
                          f"({err.strerror})") from err
    return out
