"""Argument helpers shared by the ``hil`` subcommands."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from firmware_bridge.errors import ConfigError


def parse_can_options(items: list[str]) -> dict[str, Any]:
    """``--can-option KEY=VALUE`` items → python-can interface options.

    Values are read as JSON where they parse (``port=51000`` → int,
    ``fd=true`` → bool), else kept as strings. The options are validated
    against the interface by :func:`firmware_bridge.can.bus.open_bus`.

    Raises:
        ConfigError: an item is not ``KEY=VALUE``.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError("--can-option", item, "expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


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
