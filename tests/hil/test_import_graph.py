"""No import circle in ``hil``, between modules or between its sub-packages, and every
sub-package imports only the layers below it (read from the source, AST: every import
counts, tests/support/import_graph.py). docs/design.md, "Module map", names the layers.
"""

from __future__ import annotations

from pathlib import Path

from tests.support.import_graph import circles, import_graph

REPO = Path(__file__).resolve().parents[2]
GRAPH = import_graph(REPO / "hil", "hil")

#: the sub-packages bottom up; one may import only those on an earlier line
LAYERS = (
    ("record",),
    ("sim",),
    ("riders",),
    ("scenario",),
    ("checks",),
    ("outputs",),
    ("capture", "dut"),
    ("run", "field"),
    ("campaign", "study"),
    ("cli",),
)


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "hil"


def _package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for a, targets in graph.items():
        for b in targets:
            if _package(a) != _package(b):
                out.setdefault(_package(a), set()).add(_package(b))
    return out


LEVEL = {p: i for i, layer in enumerate(LAYERS) for p in layer}


def upward(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Package edges that go to the same layer or one above."""
    return sorted((a, b) for a, bs in _package_graph(graph).items() for b in bs
                  if a != "hil" and b != "hil" and LEVEL[b] >= LEVEL[a])


def test_hil_has_no_import_circle_between_modules() -> None:
    assert "hil.checks.base" in GRAPH and "hil.cli.main" in GRAPH
    assert circles(GRAPH) == []


def test_hil_packages_import_only_the_layers_below() -> None:
    packages = {_package(m) for m in GRAPH} - {"hil"}
    assert packages == set(LEVEL), "a sub-package is missing from LAYERS (or gone)"
    assert circles(_package_graph(GRAPH)) == []
    assert upward(GRAPH) == []


def test_an_upward_import_is_seen() -> None:
    """The check bites: ``record`` importing ``cli``, or ``capture`` importing ``dut``
    (one layer), is named."""
    graph = dict(GRAPH)
    graph["hil.record.signals"] = {*graph["hil.record.signals"], "hil.cli.main"}
    graph["hil.capture.check"] = {*graph["hil.capture.check"], "hil.dut.rig"}
    assert upward(graph) == [("capture", "dut"), ("record", "cli")]
