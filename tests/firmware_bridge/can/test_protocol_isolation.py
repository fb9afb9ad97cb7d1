"""The drive seam holds: no module outside ``firmware_bridge/can/`` imports a drive
protocol's package (ODrive, CiA 402), so nothing else can know a protocol's states,
ids or error bits (issue 13). Read from the source (AST), like the firmware
isolation test, plus a fresh interpreter for the lazy factory."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
#: the protocol packages behind the seam
PROTOCOL_PACKAGES = ("firmware_bridge.can.odrive", "firmware_bridge.can.cia402")
#: modules outside firmware_bridge/can/ that may import one, and why (the protocol's
#: own peers and benchmarks of its frames)
ALLOWED = {
    "hil/sim/odrive/drive.py": "the ODrive drive simulator: speaks the protocol as the drive",
    "hil/sim/odrive/pair.py": "the ODrive simulator pair: routes frames by ODrive node id",
    "hil/sim/odrive/names.py": "the ODrive simulator's Axis_Error and AxisState names",
    "hil/sim/cia402/drive.py": "the CiA 402 drive simulator: speaks the protocol as the drive",
    "hil/sim/cia402/power.py": "the CiA 402 simulator's power state machine",
    "hil/sim/cia402/stage.py": "the CiA 402 simulator's power stage (its power states)",
    "hil/dut/drive_frames/odrive.py": "the bench's decoder of the ODrive frames it sees on the "
                                      "bus (process mode's eyes)",
    "hil/dut/drive_frames/cia402.py": "the bench's decoder of the CiA 402 frames it sees on the "
                                      "bus (process mode's eyes)",
    "bench/process_bench.py": "latency to the first ODrive Set_Input_Vel of the process controller",
    "hil/capture/decode.py": "decodes a captured ODrive log with the vendor's DBC (a capture's peer)",
    "bench/codec_bench.py": "benchmarks the ODrive codec against cantools",
    "bench/bus_floor.py": "bus cost of one ODrive Set_Input_Vel frame",
    "bench/loop_fallback.py": "loop timing with one ODrive Set_Input_Vel frame",
    "bench/cia402_bench.py": "benchmarks CiA 402 frames and decode (and canopen's own, "
                             "the peer) beside ODrive's decode",
}
SCANNED = ("firmware_bridge", "hil", "bench", "scripts")


def _imports(path: Path) -> list[str]:
    """Every module name an import statement of ``path`` names (``from a import b``
    gives ``a`` and ``a.b``: b may be a module)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            names.append(node.args[0].value)
    return names


def _is_protocol(name: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in PROTOCOL_PACKAGES)


def _offenders() -> list[str]:
    bad = []
    for top in SCANNED:
        for path in sorted((REPO / top).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel.startswith("firmware_bridge/can/") or rel in ALLOWED:
                continue
            bad += [f"{rel}: imports {n}" for n in _imports(path) if _is_protocol(n)]
    return bad


def test_no_module_outside_can_imports_a_protocol_package() -> None:
    assert _offenders() == []


def test_the_scan_sees_imports(tmp_path: Path) -> None:
    # the checker itself: each import form is found, unrelated names are not
    src = tmp_path / "m.py"
    src.write_text("import firmware_bridge.can.odrive.codec\n"
                   "from firmware_bridge.can import odrive\n"
                   "from firmware_bridge.can.cia402.link import X\n"
                   "from firmware_bridge.can import make_drive_protocol\n"
                   "from firmware_bridge.can.odrivex import y\n", encoding="utf-8")
    found = [n for n in _imports(src) if _is_protocol(n)]
    assert found == ["firmware_bridge.can.odrive.codec", "firmware_bridge.can.odrive",
                     "firmware_bridge.can.cia402.link", "firmware_bridge.can.cia402.link.X"]
    assert all((REPO / p).is_file() or p.startswith("hil/cia402") for p in ALLOWED)


_PROBE = r"""
import json, sys
import firmware_bridge.can, firmware_bridge.controller, firmware_bridge.safety
before = sorted(m for m in sys.modules if m.startswith("firmware_bridge.can."))
from firmware_bridge.can import make_drive_protocol
from firmware_bridge.config import load_vehicle
import can
bus = can.Bus(interface="virtual", channel="isolation-probe")
proto = make_drive_protocol(load_vehicle("qolo"), bus)
bus.shutdown()
print(json.dumps({"before": before, "type": type(proto).__module__ + "." + type(proto).__name__}))
"""


def test_the_factory_imports_the_protocol_only_when_chosen(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", _PROBE], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not any(_is_protocol(m) for m in out["before"]), out["before"]
    assert out["type"] == "firmware_bridge.can.odrive.link.OdriveCanSimple"
