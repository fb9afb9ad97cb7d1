"""The output folder of a run: new or empty, never a mix of two runs.

``hil run``, ``hil bench`` and ``hil calibrate`` write only after every
option and input was validated, and only into a folder that is new or empty
(or, with ``--force``, one the user chose to write over). A refused run
leaves every existing file byte-identical.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from firmware_bridge.errors import ConfigError


def add_output_arguments(p: Any, default: str = "runs/<timestamp>/") -> None:
    """``--out DIR`` (``default`` named in its help) and ``--force``, as every
    subcommand that writes a run folder takes them."""
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default {default})")
    add_force_argument(p)


def add_force_argument(p: Any) -> None:
    """``--force``: write into an ``--out`` folder that is not empty (for a subcommand
    whose ``--out`` is its own: required, or optional with another meaning)."""
    p.add_argument("--force", action="store_true",
                   help="write into an --out folder that is not empty")


def check_output_dir(out: Path, *, force: bool = False, option: str = "--out") -> None:
    """Refuse an output folder that would mix or overwrite results (touches nothing).

    Raises:
        ConfigError: ``out`` is a file, or a folder that is not empty (without ``force``).
    """
    if out.exists() and not out.is_dir():
        raise ConfigError(str(out), option, "exists and is not a folder")
    if out.is_dir() and not force:
        try:
            has_entries = any(out.iterdir())
        except OSError as err:
            raise ConfigError(str(out), option, f"cannot read the folder ({err.strerror})") from err
        if has_entries:
            raise ConfigError(str(out), option, "folder exists and is not empty (an earlier "
                              "run's results would be overwritten or mixed); give a new or "
                              "empty folder, or --force to write into it")


def claim_output_dir(out: Path, *, force: bool = False, option: str = "--out") -> Path:
    """Check (see :func:`check_output_dir`), then create the folder and its parents.

    Raises:
        ConfigError: refused by the check, or the folder cannot be created.
    """
    check_output_dir(out, force=force, option=option)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(str(out), option, f"cannot create the output folder "
                          f"({err.strerror})") from err
    return out


__all__ = ["add_force_argument", "add_output_arguments", "check_output_dir", "claim_output_dir"]
