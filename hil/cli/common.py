"""Argument helpers shared by the ``hil`` subcommands."""

from __future__ import annotations

from firmware_bridge.can.bus import parse_can_options

__all__ = ["parse_can_options"]


