"""The repo's DBCs of the ODrive CAN Simple frames (one per firmware generation),
and a variant for any node ids.

``odrive_cansimple_0.5.dbc`` and ``odrive_cansimple_0.6.dbc`` (beside this
module) describe node ids 0 and 1, the vehicle defaults, as messages ``Axis0_*``
and ``Axis1_*``; cantools, SavvyCAN and Vector tools open them. For other node ids, :func:`dbc_for_nodes` builds the same
messages programmatically from the file's ``Axis0_*`` definitions (one source of
truth), and :func:`write_dbc_for_nodes` writes them as a DBC file.

cantools is used here only (tests, benchmark, log tooling); the hot path uses the
``struct`` codecs of :mod:`firmware_bridge.can.odrive.codec`.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from pathlib import Path

import cantools
from cantools.database.can import Database, Node

from firmware_bridge.can.odrive.codec import CMD_MASK, GENERATIONS, MAX_NODE_ID, NODE_SHIFT


def dbc_path(generation: str) -> Path:
    """The shipped DBC of a firmware generation (``"0.5"`` or ``"0.6"``).

    Raises:
        KeyError: an unknown generation.
    """
    return Path(__file__).with_name(GENERATIONS[generation].dbc_file)


#: node ids described by the shipped file
DBC_NODE_IDS = (0, 1)
HOST_NODE = "Host"


def load_dbc(generation: str) -> Database:
    """A generation's shipped DBC (node ids 0 and 1) as a cantools database."""
    db = cantools.database.load_file(str(dbc_path(generation)), strict=True)
    assert isinstance(db, Database)
    return db


def message_name(node_id: int, command: str) -> str:
    """DBC message name of a command for a node, e.g. ``Axis1_Set_Input_Vel``."""
    return f"Axis{node_id}_{command}"


def dbc_for_nodes(node_ids: Iterable[int], generation: str) -> Database:
    """The same messages as the shipped DBC, for the given node ids.

    Built from the shipped file's ``Axis0_*`` messages: each is copied with
    ``frame_id = node_id << 5 | cmd_id`` and renamed ``Axis<node_id>_<command>``;
    the drive node is renamed ``ODrive_Node<node_id>``.

    Raises:
        ValueError: a node id outside 0..63, or a node id given twice.
    """
    ids = list(node_ids)
    if len(set(ids)) != len(ids):
        raise ValueError(f"node ids given twice: {ids}")
    for nid in ids:
        if not 0 <= nid <= MAX_NODE_ID:
            raise ValueError(f"node id {nid} outside 0..{MAX_NODE_ID}")
    base = load_dbc(generation)
    templates = [m for m in base.messages if (m.frame_id >> NODE_SHIFT) == 0]
    messages = []
    for nid in ids:
        drive = f"ODrive_Node{nid}"
        for tmpl in templates:
            msg = copy.deepcopy(tmpl)
            msg.frame_id = (nid << NODE_SHIFT) | (tmpl.frame_id & CMD_MASK)
            msg.name = message_name(nid, tmpl.name.split("_", 1)[1])
            msg.senders[:] = [drive if s == "ODrive_Node0" else s for s in msg.senders]
            for sig in msg.signals:
                sig.receivers[:] = [drive if r == "ODrive_Node0" else r for r in sig.receivers]
            messages.append(msg)
    nodes = [Node(HOST_NODE)] + [Node(f"ODrive_Node{nid}") for nid in ids]
    db = Database(messages=messages, nodes=nodes, version=base.version,
                  dbc_specifics=base.dbc)
    db.refresh()
    return db


def write_dbc_for_nodes(node_ids: Iterable[int], generation: str, path: str | Path) -> Path:
    """Write :func:`dbc_for_nodes` as a DBC file (for SavvyCAN, Vector, cantools CLI)."""
    out = Path(path)
    out.write_text(dbc_for_nodes(node_ids, generation).as_dbc_string(), encoding="ascii")
    return out


__all__ = ["DBC_NODE_IDS", "dbc_for_nodes", "dbc_path", "load_dbc", "message_name",
           "write_dbc_for_nodes"]
