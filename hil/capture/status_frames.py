"""The controller's own status frames in a capture (docs/design.md, the program).

The vehicle program publishes its state on the bus in frames described by
``firmware_bridge/can/qolo_controller.dbc`` (sender node ``Qolo_Controller``):
state, fault cause code (the :class:`~firmware_bridge.faults.FaultKind` value
table), backward gate, intent active, v_cmd, ω_cmd, COP δ and drive pressure P.
This module is the only place that knows those frames: :func:`default_decoder`
returns a :class:`StatusDecoder` when the DBC file exists (None otherwise),
and ``hil check-log`` merges what it decodes into the rebuilt table. Without the
file, the checks that need these signals are reported as not run.

DBC signals are matched to table columns by :data:`STATUS_COLUMNS` (names
compared case-insensitively, ignoring ``_``), so the DBC may spell them
``State`` or ``Controller_State``. Values are held from each status frame to the
next, onto the rows of the motion-tick grid: a status frame belongs to the row of the
tick it follows (sent right after that tick's commands, on the wire a little later).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import cantools
import numpy as np
from cantools.database.can import Database

import firmware_bridge.can
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultKind
from firmware_bridge.states import ControllerState
from hil.record.signals import Event, EventKind

if TYPE_CHECKING:
    from hil.capture.frames import Frames

#: where the vehicle program's status DBC lives (added by the program work)
STATUS_DBC_PATH = Path(firmware_bridge.can.__file__).with_name("qolo_controller.dbc")

#: table column ← accepted DBC signal names (normalised: lower case, no ``_``)
STATUS_COLUMNS: dict[str, tuple[str, ...]] = {
    "state": ("state", "controllerstate"),
    "fault_cause": ("faultcause", "faultkind", "cause", "faultcausecode"),
    "backward_gate": ("backwardgate", "gate", "backwardgateopen"),
    "intent_active": ("intentactive", "active"),
    "status_v_cmd_mps": ("vcmd", "vcmdmps"),
    "status_omega_cmd_radps": ("omegacmd", "omegacmdradps", "wcmd"),
    "cop": ("cop", "copdelta", "delta"),
    "pressure": ("pressure", "p", "drivepressure"),
}


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


class StatusDecoder:
    """Decodes the controller's status frames of a capture with a cantools database.

    Raises:
        ConfigError: the DBC cannot be read, or describes no status signal.
    """

    def __init__(self, dbc_path: str | Path) -> None:
        self.path = Path(dbc_path)
        try:
            db = cantools.database.load_file(str(self.path), strict=True)
        except Exception as err:
            raise ConfigError(str(self.path), "", f"not a readable DBC ({err})") from err
        assert isinstance(db, Database)
        self.db = db
        #: frame id -> [(DBC signal, column)]
        self.signals: dict[int, list[tuple[str, str]]] = {}
        lookup = {alias: col for col, aliases in STATUS_COLUMNS.items() for alias in aliases}
        for msg in db.messages:
            pairs = [(s.name, lookup[_norm(s.name)]) for s in msg.signals
                     if _norm(s.name) in lookup]
            if pairs:
                self.signals[msg.frame_id] = pairs
        if not self.signals:
            raise ConfigError(str(self.path), "", "no status signal (expected some of: "
                              f"{', '.join(STATUS_COLUMNS)})")

    @property
    def frame_ids(self) -> tuple[int, ...]:
        return tuple(self.signals)

    def decode(self, frames: Frames,
               row_t: np.ndarray) -> tuple[dict[str, np.ndarray], list[Event], int]:
        """(columns held onto ``row_t``, state/fault events, number of status frames).

        Frames of a status id with the wrong length are skipped (the drive decoder
        refuses a capture where they dominate). ``fault_latched`` is derived as
        ``fault_cause != NONE`` where the cause is present.
        """
        t_list: dict[str, list[float]] = {}
        v_list: dict[str, list[float]] = {}
        n = 0
        for fid, pairs in self.signals.items():
            msg = self.db.get_message_by_frame_id(fid)
            sel = np.flatnonzero((frames.ids == fid) & ~frames.remote & (frames.dlc == msg.length))
            for i in sel:
                vals = msg.decode(frames.data[i], decode_choices=False)
                n += 1
                for sig, col in pairs:
                    t_list.setdefault(col, []).append(float(frames.t_s[i]))
                    v_list.setdefault(col, []).append(float(vals[sig]))  # type: ignore[call-overload,index,arg-type]
        cols: dict[str, np.ndarray] = {}
        for col, ts in t_list.items():
            t = np.asarray(ts)
            order = np.argsort(t, kind="stable")
            x = np.asarray(v_list[col])[order]
            # a status frame belongs to the tick it follows (the controller sends it
            # right after the tick's commands): the row whose tick opened last before it
            row_of = np.searchsorted(row_t, t[order] + 1e-9, side="right") - 1
            k = np.searchsorted(row_of, np.arange(len(row_t)), side="right") - 1
            cols[col] = np.where(k >= 0, x[np.maximum(k, 0)], np.nan)
        if "fault_cause" in cols:
            cause = cols["fault_cause"]
            cols["fault_latched"] = np.where(np.isnan(cause), np.nan,
                                             (cause != FaultKind.NONE).astype(np.float64))
        return cols, _events(cols, row_t), n


def _events(cols: dict[str, np.ndarray], t: np.ndarray) -> list[Event]:
    out: list[Event] = []
    for col, kind in (("state", "state"), ("fault_cause", "info")):
        if col not in cols:
            continue
        x = cols[col]
        change = np.concatenate(([True], x[1:] != x[:-1])) & ~np.isnan(x)
        for i in np.flatnonzero(change):
            v = int(x[i])
            if col == "state":
                name = ControllerState(v).name if v in ControllerState._value2member_map_ else v
                out.append(Event(float(t[i]), EventKind.STATE, "INFO", f"controller state {name}"))
            elif v:
                name = FaultKind(v).name if v in FaultKind._value2member_map_ else v
                out.append(Event(float(t[i]), EventKind.INFO, "ERROR", f"controller fault cause {name}"))
    return out


def default_decoder() -> StatusDecoder | None:
    """The status decoder of the repository's status DBC, or None while it does not exist."""
    return StatusDecoder(STATUS_DBC_PATH) if STATUS_DBC_PATH.is_file() else None


__all__ = ["STATUS_COLUMNS", "STATUS_DBC_PATH", "StatusDecoder", "default_decoder"]
