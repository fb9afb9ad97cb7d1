"""The simulated drive's PDOs per CiA 301: what an SDO write to a PDO parameter must be
refused for, and the PDOs the drive runs in NMT Operational.

Configuration (1400h-15FFh RPDO and 1800h-19FFh TPDO communication parameters, 1600h
and 1A00h mapping parameters) lives in canopen's ``LocalNode`` data store like every
other object; :func:`check_write` is called from the node's write callback before a
value is stored and raises canopen's ``SdoAbortedError`` with the code CiA 301 gives:

- a mapping entry for an object that does not exist (0602 0000h) or a sub-index that
  does not exist (0609 0011h); an object that cannot be mapped, in that direction
  (an RPDO entry must be writable, a TPDO entry readable) or with another length
  (0604 0041h);
- more than 8 entries or more than 64 bits (0604 0042h);
- a mapping written while the PDO is valid, or an entry while the count is not 0
  (0800 0022h, "present device state"; CANopenNode answers 0601 0000h, lely
  0609 0030h: the standard only asks for the refusal);
- a COB-ID with bits 11..29 set, a valid PDO given another CAN-ID, or made valid with
  no mapping, and a reserved transmission type 241..253 (0609 0030h).

At NMT start (and after a PDO parameter changes in Operational) :func:`read_pdos` turns
the configuration into :class:`Rpdo`/:class:`Tpdo` records with one precompiled
``struct`` per payload; the drive runs them (the hot path never goes through canopen's
``PdoMap`` variables).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from canopen.objectdictionary import ODArray, ODRecord, ODVariable
from canopen.sdo.exceptions import SdoAbortedError

RPDO_COMM, RPDO_MAP, TPDO_COMM, TPDO_MAP = 0x1400, 0x1600, 0x1800, 0x1A00
PDO_RANGE = 0x200           # 512 PDOs of each kind
PDO_NOT_VALID = 1 << 31
MAX_ENTRIES, MAX_BITS = 8, 64
#: SDO abort codes (CiA 301 table "SDO abort codes")
ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUB = 0x06090011
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_VALUE_RANGE = 0x06090030
ABORT_DEVICE_STATE = 0x08000022
_INT_FORMATS = "bBhHiIlLqQf"


def pdo_kind(index: int) -> tuple[bool, bool] | None:
    """(is an RPDO, is the mapping parameter) of a PDO parameter index, else None."""
    for base, rx, mapping in ((RPDO_COMM, True, False), (RPDO_MAP, True, True),
                              (TPDO_COMM, False, False), (TPDO_MAP, False, True)):
        if base <= index < base + PDO_RANGE:
            return rx, mapping
    return None


def _u(node: Any, index: int, sub: int) -> int:
    return int.from_bytes(node.get_data(index, sub), "little")


def _has(node: Any, index: int, sub: int) -> bool:
    od = node.object_dictionary
    if index not in od:
        return False
    obj = od[index]
    return sub in obj if isinstance(obj, (ODRecord, ODArray)) else sub == 0


def od_variable(node: Any, index: int, sub: int) -> ODVariable:
    """The dictionary's variable (raises the SDO abort for a missing object/sub-index)."""
    od = node.object_dictionary
    if index not in od:
        raise SdoAbortedError(ABORT_NO_OBJECT)
    obj = od[index]
    if isinstance(obj, (ODRecord, ODArray)):
        if sub not in obj:
            raise SdoAbortedError(ABORT_NO_SUB)
        return obj[sub]
    if sub != 0:
        raise SdoAbortedError(ABORT_NO_SUB)
    return obj


def entry_format(node: Any, entry: int, rpdo: bool) -> str:
    """The ``struct`` format character of a mapping entry (index << 16 | sub << 8 | bits).

    Raises:
        SdoAbortedError: no such object/sub-index, or it cannot be mapped so.
    """
    var = od_variable(node, entry >> 16, (entry >> 8) & 0xFF)
    st = ODVariable.STRUCT_TYPES.get(var.data_type or -1)
    fmt = st.format[-1] if isinstance(st, struct.Struct) else ""
    usable = var.writable if rpdo else var.readable
    if (not var.pdo_mappable or not usable or fmt not in _INT_FORMATS
            or struct.calcsize("<" + fmt) * 8 != entry & 0xFF):
        raise SdoAbortedError(ABORT_NOT_MAPPABLE)
    return fmt


def _valid(node: Any, comm: int) -> bool:
    return not _u(node, comm, 1) & PDO_NOT_VALID


def _check_count(node: Any, mapping: int, rpdo: bool, count: int) -> None:
    if count > MAX_ENTRIES:
        raise SdoAbortedError(ABORT_PDO_LENGTH)
    bits = 0
    for sub in range(1, count + 1):
        if not _has(node, mapping, sub):
            raise SdoAbortedError(ABORT_PDO_LENGTH)
        e = _u(node, mapping, sub)
        entry_format(node, e, rpdo)
        bits += e & 0xFF
    if bits > MAX_BITS:
        raise SdoAbortedError(ABORT_PDO_LENGTH)


def check_write(node: Any, index: int, sub: int, value: int) -> bool:
    """Refuse an SDO write to a PDO parameter as CiA 301 says (see the module); True
    if ``index`` is a PDO parameter (the drive then re-reads its PDOs).

    Raises:
        SdoAbortedError: the write is refused (nothing is stored).
    """
    kind = pdo_kind(index)
    if kind is None:
        return False
    rpdo, mapping = kind
    n = index - (RPDO_MAP if rpdo else TPDO_MAP) if mapping else index - (
        RPDO_COMM if rpdo else TPDO_COMM)
    comm = (RPDO_COMM if rpdo else TPDO_COMM) + n
    if mapping:
        if _has(node, comm, 1) and _valid(node, comm):
            raise SdoAbortedError(ABORT_DEVICE_STATE)
        if sub == 0:
            _check_count(node, index, rpdo, value)
        else:
            if _u(node, index, 0) != 0:
                raise SdoAbortedError(ABORT_DEVICE_STATE)
            if value:
                entry_format(node, value, rpdo)
        return True
    if sub == 1:
        if value & 0x3FFFF800:
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        if not value & PDO_NOT_VALID:
            old = _u(node, comm, 1)
            mp = (RPDO_MAP if rpdo else TPDO_MAP) + n
            if (not old & PDO_NOT_VALID and (old & 0x7FF) != (value & 0x7FF)) or (
                    not _has(node, mp, 0) or _u(node, mp, 0) == 0):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
    elif sub == 2 and 241 <= value <= 253:
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    return True


# -- the PDOs a drive runs ----------------------------------------------------------------
@dataclass(slots=True)
class Rpdo:
    """A valid RPDO: its COB-ID, synchronous (transmission type 0..240) or not, the
    deadline (event timer, ns; 0: none), its payload and the objects it writes."""

    cob_id: int
    synchronous: bool
    deadline_ns: int
    codec: struct.Struct
    entries: tuple[tuple[int, int], ...]
    setters: list[tuple[int, Callable[[Any], None]]] = field(default_factory=list)
    last_rx_ns: int | None = None   # deadline monitoring starts at the first reception
    timed_out: bool = False
    pending: tuple[Any, ...] | None = None   # a synchronous RPDO waits for the SYNC


@dataclass(slots=True)
class Tpdo:
    """A valid TPDO: its COB-ID, transmission type (1..240 every n-th SYNC, 0 acyclic
    synchronous, 254/255 event-driven), event timer and inhibit time (ns), payload and
    the objects it reads."""

    cob_id: int
    trans_type: int
    event_ns: int
    inhibit_ns: int
    codec: struct.Struct
    entries: tuple[tuple[int, int], ...]
    getters: list[Callable[[], Any]] = field(default_factory=list)
    next_timer_ns: int | None = None
    last_tx_ns: int | None = None
    event: bool = True        # a transmission is due on the next chance (first at start)

    @property
    def synchronous(self) -> bool:
        return self.trans_type <= 240


def _layout(node: Any, mapping: int, rpdo: bool) -> tuple[struct.Struct, tuple[
        tuple[int, int], ...]]:
    fmts, entries = "<", []
    for sub in range(1, _u(node, mapping, 0) + 1):
        e = _u(node, mapping, sub)
        fmts += entry_format(node, e, rpdo)
        entries.append((e >> 16, (e >> 8) & 0xFF))
    return struct.Struct(fmts), tuple(entries)


def _opt(node: Any, index: int, sub: int) -> int:
    return _u(node, index, sub) if _has(node, index, sub) else 0


def read_pdos(node: Any) -> tuple[list[Rpdo], list[Tpdo]]:
    """Every valid RPDO and TPDO of the node's dictionary now."""
    od = node.object_dictionary
    rpdos: list[Rpdo] = []
    tpdos: list[Tpdo] = []
    for n in range(PDO_RANGE):
        for rpdo, comm, mapping in ((True, RPDO_COMM + n, RPDO_MAP + n),
                                    (False, TPDO_COMM + n, TPDO_MAP + n)):
            if comm not in od or mapping not in od or not _valid(node, comm):
                continue
            cob = _u(node, comm, 1) & 0x7FF
            trans = _u(node, comm, 2)
            codec, entries = _layout(node, mapping, rpdo)
            timer_ns = _opt(node, comm, 5) * 1_000_000
            if rpdo:
                rpdos.append(Rpdo(cob, trans <= 240, timer_ns, codec, entries))
            else:
                tpdos.append(Tpdo(cob, trans, timer_ns, _opt(node, comm, 3) * 100_000, codec,
                                  entries))
    return rpdos, tpdos


__all__ = ["ABORT_DEVICE_STATE", "ABORT_NOT_MAPPABLE", "ABORT_NO_OBJECT", "ABORT_NO_SUB",
           "ABORT_PDO_LENGTH", "ABORT_VALUE_RANGE", "PDO_NOT_VALID", "Rpdo", "Tpdo",
           "check_write", "entry_format", "od_variable", "pdo_kind", "read_pdos"]
