"""The machine a figure was measured on."""

from __future__ import annotations

import os
import platform
import sys
from importlib import metadata
from typing import Any


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """Cores, CPU model, load average, Python and library versions."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cores": os.cpu_count(),
        "cores_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu": cpu, "platform": platform.platform(),
        "python": sys.version.split()[0], "implementation": platform.python_implementation(),
        "numpy": _version("numpy"), "python-can": _version("python-can"),
        "cantools": _version("cantools"), "rerun-sdk": _version("rerun-sdk"),
        "loadavg_at_start": load,
    }


def machine_line(info: dict[str, Any]) -> str:
    return (f"{info['cores']} cores ({info['cpu']}), Python {info['python']}, "
            f"numpy {info['numpy']}, python-can {info['python-can']}, "
            f"cantools {info['cantools']}, rerun-sdk {info['rerun-sdk']}, "
            f"load {info['loadavg_at_start']}")
