"""CiA 301 / CiA 402 frames and states as pure functions: no I/O, no clock.

COB-IDs of the predefined connection set (CiA 301): NMT 000h, SYNC 080h, EMCY
080h + node, TPDO1 180h + node, TPDO2 280h + node, RPDO1 200h + node, SDO
server to client 580h + node, client to server 600h + node, heartbeat 700h + node.
The power state machine (CiA 402-2, statusword 6041h bits 0-3, 5, 6; controlword
6040h bits 0-3, 7) is :func:`power_state` and :func:`next_controlword`.
"""

from __future__ import annotations

import struct
from enum import IntEnum

from canopen.emcy import EmcyError
from canopen.nmt import NMT_STATES
from canopen.sdo.exceptions import SdoAbortedError

from firmware_bridge.can.frame import Frame

COB_NMT, COB_SYNC = 0x000, 0x080
COB_EMCY, COB_TPDO1, COB_TPDO2, COB_RPDO1 = 0x080, 0x180, 0x280, 0x200
COB_SDO_TX, COB_SDO_RX, COB_HEARTBEAT = 0x580, 0x600, 0x700
#: NMT command specifiers (CiA 301 7.2.8.3.1)
NMT_START, NMT_STOP, NMT_PRE_OPERATIONAL, NMT_RESET_NODE, NMT_RESET_COMM = (
    0x01, 0x02, 0x80, 0x81, 0x82)
#: heartbeat states (CiA 301 7.2.8.3.2.1)
HB_BOOTUP, HB_STOPPED, HB_OPERATIONAL, HB_PRE_OPERATIONAL = 0x00, 0x04, 0x05, 0x7F
#: SDO command specifiers
SDO_DOWNLOAD_RESPONSE = 0x60
SDO_UPLOAD_REQUEST = 0x40
SDO_UPLOAD_RESPONSE = 0x40     # scs 2 (bits 7..5); e (bit 1), s (bit 0), n (bits 3..2)
SDO_ABORT = 0x80
_SDO_EXPEDITED = {1: 0x2F, 2: 0x2B, 3: 0x27, 4: 0x23}  # ccs 1, e = s = 1, n = 4 - size
_SDO_HEAD = struct.Struct("<BHB")
_SDO_ABORT = struct.Struct("<BHBL")
_EMCY = struct.Struct("<HB5s")


class PowerState(IntEnum):
    """The CiA 402 power state machine (statusword decoded by :func:`power_state`)."""

    NOT_READY_TO_SWITCH_ON = 0
    SWITCH_ON_DISABLED = 1
    READY_TO_SWITCH_ON = 2
    SWITCHED_ON = 3
    OPERATION_ENABLED = 4
    QUICK_STOP_ACTIVE = 5
    FAULT_REACTION_ACTIVE = 6
    FAULT = 7

    @property
    def label(self) -> str:
        """The standard's name, ``"Switch on disabled"``."""
        return self.name.replace("_", " ").capitalize()


class Controlword(IntEnum):
    """Controlword commands (CiA 402-2 table 'Command coding')."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007          # also "disable operation"
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080        # acts on the rising edge of bit 7


#: (mask, value, state), checked in order (CiA 402-2 table 'State coding')
_STATE_CODING = (
    (0x004F, 0x0000, PowerState.NOT_READY_TO_SWITCH_ON),
    (0x004F, 0x0040, PowerState.SWITCH_ON_DISABLED),
    (0x006F, 0x0021, PowerState.READY_TO_SWITCH_ON),
    (0x006F, 0x0023, PowerState.SWITCHED_ON),
    (0x006F, 0x0027, PowerState.OPERATION_ENABLED),
    (0x006F, 0x0007, PowerState.QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, PowerState.FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, PowerState.FAULT),
)


def power_state(statusword: int) -> PowerState | None:
    """The power state a statusword encodes (None: no valid coding)."""
    for mask, value, state in _STATE_CODING:
        if statusword & mask == value:
            return state
    return None


def next_controlword(state: PowerState | None) -> int:
    """The controlword that moves a drive one step towards Operation enabled."""
    if state is PowerState.SWITCH_ON_DISABLED:
        return Controlword.SHUTDOWN
    if state is PowerState.READY_TO_SWITCH_ON:
        return Controlword.SWITCH_ON
    if state in (PowerState.SWITCHED_ON, PowerState.OPERATION_ENABLED):
        return Controlword.ENABLE_OPERATION
    if state is PowerState.FAULT:
        return Controlword.FAULT_RESET
    # not ready, fault reaction, quick stop active, unknown: leave it disabled
    return Controlword.DISABLE_VOLTAGE


# -- frames ---------------------------------------------------------------------------
def _frame(cob_id: int, data: bytes | bytearray) -> Frame:
    return Frame(arbitration_id=cob_id, is_extended_id=False, is_rx=False, data=data)


def nmt_frame(command: int, node_id: int) -> Frame:
    """NMT command to one node (0: all nodes)."""
    return _frame(COB_NMT, bytes((command, node_id)))


def sync_frame() -> Frame:
    """The SYNC object without a counter (DLC 0)."""
    return _frame(COB_SYNC, b"")


def sdo_download(node_id: int, index: int, sub: int, data: bytes) -> Frame:
    """An expedited SDO download (write 1..4 bytes) to a node's SDO server."""
    cs = _SDO_EXPEDITED[len(data)]
    return _frame(COB_SDO_RX + node_id, _SDO_HEAD.pack(cs, index, sub) + data.ljust(4, b"\0"))


def sdo_upload(node_id: int, index: int, sub: int) -> Frame:
    """An SDO upload request (read an object) to a node's SDO server."""
    return _frame(COB_SDO_RX + node_id, _SDO_HEAD.pack(SDO_UPLOAD_REQUEST, index, sub)
                  + b"\0\0\0\0")


def pdo_frame(cob_id: int, payload: bytes | bytearray) -> Frame:
    """A PDO (RPDO to a drive) with its packed payload."""
    return _frame(cob_id, payload)


# -- received frames --------------------------------------------------------------------
def sdo_reply(data: bytes | bytearray) -> tuple[int, int, int, int | None]:
    """(command, index, sub, abort code or None) of a server's 8-byte reply."""
    cs, index, sub = _SDO_HEAD.unpack_from(data)
    if cs == SDO_ABORT:
        return cs, index, sub, _SDO_ABORT.unpack_from(data)[3]
    return cs, index, sub, None


def sdo_expedited_data(data: bytes | bytearray) -> bytes | None:
    """The value bytes of an expedited upload response (None: not one, e.g. the
    start of a segmented upload)."""
    cs = data[0]
    if cs & 0xE0 != SDO_UPLOAD_RESPONSE or not cs & 0x02:
        return None
    size = 4 - (cs >> 2 & 0x03) if cs & 0x01 else 4
    return bytes(data[4:4 + size])


def abort_text(code: int) -> str:
    """The abort code's meaning per CiA 301 (canopen's table)."""
    return str(SdoAbortedError(code))


def emcy_fields(data: bytes | bytearray) -> tuple[int, int, bytes]:
    """(error code, error register, manufacturer bytes) of an 8-byte EMCY."""
    code, register, extra = _EMCY.unpack_from(data)
    return code, register, extra


def emcy_text(code: int) -> str:
    """``EMCY 0x5000 (Device Hardware)``: canopen's description of an EMCY code."""
    desc = EmcyError(code, 0, b"", 0.0).get_desc()
    return f"EMCY 0x{code:04X}" + (f" ({desc})" if desc else "")


def nmt_state_name(state: int) -> str:
    """canopen's name of a heartbeat state (``OPERATIONAL``), or ``state N``."""
    return NMT_STATES.get(state, f"state {state}")


__all__ = [
    "COB_EMCY", "COB_HEARTBEAT", "COB_NMT", "COB_RPDO1", "COB_SDO_RX", "COB_SDO_TX",
    "COB_SYNC", "COB_TPDO1", "COB_TPDO2", "HB_BOOTUP", "HB_OPERATIONAL", "HB_PRE_OPERATIONAL",
    "HB_STOPPED", "NMT_PRE_OPERATIONAL", "NMT_START", "Controlword", "PowerState",
    "abort_text", "emcy_fields", "emcy_text", "next_controlword", "nmt_frame", "nmt_state_name",
    "pdo_frame", "power_state", "sdo_download", "sdo_expedited_data", "sdo_reply",
    "sdo_upload", "sync_frame",
]
