"""The CiA 402 drive's object dictionary, read from its EDS with ``canopen``, and
what the vehicle file asks of it, checked at load.

:func:`load_drive_od` parses the EDS (``canopen.import_od``) and checks every object
the master reads or writes: present, with an access type that allows it (read:
``ro``/``rw``/``rwr``/``rww``/``const``; write: ``rw``/``wo``/``rwr``/``rww``) and the data
type CiA 301/402 give it (:data:`NEEDED`); :func:`pdo_layout` turns a PDO mapping
of the vehicle file into ``struct`` codecs (built once: the 500 Hz path packs
with them), each mapped object PDO-mappable and readable (TPDO) or writable
(RPDO); :func:`check_vehicle` runs every check of a ``drive.protocol: cia402``
vehicle (the EDS, the mapping, the velocity unit against 60A9h, the worst-case
bus load) and refuses the file with one :class:`ConfigError` line naming the
object and what was expected.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import canopen
from canopen.objectdictionary import ODArray, ODRecord, ODVariable, datatypes

from firmware_bridge.can.busload import frame_bits
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.errors import ConfigError

if TYPE_CHECKING:
    from firmware_bridge.config.vehicle import VehicleConfig

#: the objects a CiA 402 velocity drive must have for this protocol
MANDATORY = {0x6040: "Controlword", 0x6041: "Statusword", 0x60FF: "Target velocity",
             0x606C: "Velocity actual value"}
#: objects written at start-up (needed in the EDS too)
CONFIGURED = {0x1017: "Producer heartbeat time", 0x6060: "Modes of operation",
              0x1400: "RPDO1 communication parameter", 0x1600: "RPDO1 mapping parameter",
              0x1800: "TPDO1 communication parameter", 0x1A00: "TPDO1 mapping parameter"}
_T = datatypes
#: every object the master reads ("r") or writes ("w") at start-up or in the PDOs,
#: with its CiA 301 / CiA 402 data type: (index, sub) → (name, data type, access)
NEEDED: dict[tuple[int, int], tuple[str, int, str]] = {
    (0x6040, 0): ("Controlword", _T.UNSIGNED16, "w"),
    (0x6041, 0): ("Statusword", _T.UNSIGNED16, "r"),
    (0x60FF, 0): ("Target velocity", _T.INTEGER32, "w"),
    (0x606C, 0): ("Velocity actual value", _T.INTEGER32, "r"),
    (0x6060, 0): ("Modes of operation", _T.INTEGER8, "w"),
    (0x6061, 0): ("Modes of operation display", _T.INTEGER8, "r"),
    (0x1017, 0): ("Producer heartbeat time", _T.UNSIGNED16, "w"),
    **{(comm, sub): (f"{what} {name}", dt, "w") for comm, what in (
        (0x1400, "RPDO1"), (0x1800, "TPDO1")) for sub, name, dt in (
        (1, "COB-ID", _T.UNSIGNED32), (2, "transmission type", _T.UNSIGNED8),
        (5, "event timer", _T.UNSIGNED16))},
    (0x1600, 0): ("RPDO1 number of mapped objects", _T.UNSIGNED8, "w"),
    (0x1A00, 0): ("TPDO1 number of mapped objects", _T.UNSIGNED8, "w"),
}
#: with ``drive.identity``: 1018h's sub-indices read back
IDENTITY = {1: "Vendor-ID", 2: "Product code", 3: "Revision number"}
_READ = ("ro", "rw", "rwr", "rww", "const")
_WRITE = ("rw", "wo", "rwr", "rww")
_TYPE_NAMES = {v: k for k, v in vars(datatypes).items() if k.isupper() and isinstance(v, int)}


def _type_name(data_type: int | None) -> str:
    return f"{_TYPE_NAMES.get(data_type or -1, 'unknown')} (DataType 0x{data_type or 0:04X})"


def check_object(od: canopen.ObjectDictionary, index: int, sub: int, name: str,
                 data_type: int, access: str, *, eds: str, where: str, key: str) -> None:
    """One object the master uses: present, readable or writable, of its data type.

    Raises:
        ConfigError: naming the object and what was expected of it.
    """
    obj = f"{index:04X}h:{sub:02X} ({name})"
    try:
        var = od_variable(od, index, sub)
    except KeyError:
        raise ConfigError(where, key, f"EDS {eds} lacks object {obj}") from None
    ok = _READ if access == "r" else _WRITE
    if var.access_type not in ok:
        raise ConfigError(where, key, f"EDS {eds}: object {obj} must be "
                          f"{'readable' if access == 'r' else 'writable'} (AccessType "
                          f"{'/'.join(ok)}), is {var.access_type}")
    if var.data_type != data_type:
        raise ConfigError(where, key, f"EDS {eds}: object {obj} must be "
                          f"{_type_name(data_type)}, is {_type_name(var.data_type)}")


#: 60A9h "SI unit velocity" values (CiA 402-2): revolutions per minute, increments/s
SI_UNIT_RPM = 0x00B44700
SI_UNIT_INC_PER_S = 0x00B50300
_SI_UNITS = {"rpm": SI_UNIT_RPM, "increments_per_s": SI_UNIT_INC_PER_S}
PDO_MAX_BITS = 64
SHIPPED_DIR = Path(__file__).parent


def resolve_eds(eds_path: str, vehicle_path: Path | None) -> Path:
    """The EDS file: relative to the vehicle file, else a file shipped beside this module."""
    p = Path(eds_path)
    if p.is_absolute():
        return p
    if vehicle_path is not None and (vehicle_path.parent / p).exists():
        return (vehicle_path.parent / p).resolve()
    if (SHIPPED_DIR / p.name).exists() and p.name == eds_path:
        return SHIPPED_DIR / p.name
    return (vehicle_path.parent / p).resolve() if vehicle_path is not None else p.resolve()


def load_drive_od(eds: Path, node_id: int, *, file: str = "", key: str = "drive.eds_path",
                  identity: bool = False) -> canopen.ObjectDictionary:
    """Parse an EDS for one node and check every object the master uses
    (:data:`NEEDED`, and 1018h's with ``identity``).

    Raises:
        ConfigError: the file is missing, cannot be read or does not parse, or an
            object is missing, not accessible as needed or of another data type.
    """
    where = file or str(eds)
    if not eds.is_file():
        raise ConfigError(where, key, f"EDS file {eds} not found")
    try:
        with eds.open("rb") as fh:
            fh.read(1)
    except OSError as err:
        raise ConfigError(where, key, f"EDS file {eds} cannot be read: "
                          f"{err.strerror or err}") from None
    try:
        od = canopen.import_od(str(eds), node_id)
    except Exception as err:  # noqa: BLE001 - configparser, ValueError, ObjectDictionaryError
        raise ConfigError(where, key, f"EDS {eds} does not parse: "
                          f"{type(err).__name__}: {' '.join(str(err).split())}") from None
    for index, name in {**MANDATORY, **CONFIGURED}.items():
        if index not in od:
            raise ConfigError(where, key, f"EDS {eds.name} lacks the mandatory object "
                              f"{index:04X}h ({name})")
    for (index, sub), (name, dt, access) in NEEDED.items():
        check_object(od, index, sub, name, dt, access, eds=eds.name, where=where, key=key)
    if identity:
        for sub, name in IDENTITY.items():
            check_object(od, 0x1018, sub, name, _T.UNSIGNED32, "r", eds=eds.name, where=where,
                         key="drive.identity")
    return od


def od_variable(od: canopen.ObjectDictionary, index: int, sub: int) -> ODVariable:
    """One variable of the dictionary (KeyError if absent)."""
    obj = od[index]
    if isinstance(obj, (ODRecord, ODArray)):
        return obj[sub]
    return obj


def parse_entry(text: str) -> tuple[int, int]:
    """``"6040:00"`` → (0x6040, 0)."""
    idx, sub = text.split(":")
    return int(idx, 16), int(sub, 16)


@dataclass(frozen=True, slots=True)
class PdoLayout:
    """A PDO's payload: its objects, their bit lengths, and one ``struct``."""

    entries: tuple[tuple[int, int], ...]    # (index, sub-index)
    bits: tuple[int, ...]                   # bit length of each
    codec: struct.Struct                    # the whole payload, little-endian

    @property
    def length(self) -> int:
        """Payload bytes."""
        return self.codec.size

    def mapping_values(self) -> list[int]:
        """The values of the mapping parameter's entries (1600h/1A00h sub 1..n)."""
        return [i << 16 | s << 8 | b for (i, s), b in zip(self.entries, self.bits, strict=True)]


def pdo_layout(od: canopen.ObjectDictionary, entries: list[str], *, file: str = "",
               key: str = "", rpdo: bool = False) -> PdoLayout:
    """The layout of a PDO mapping, from the EDS's data types.

    Raises:
        ConfigError: an object is not in the EDS, not PDO-mappable, not writable
            (an RPDO's) or readable (a TPDO's), not of a whole-byte integer type,
            or the mapping does not fit 8 bytes.
    """
    fmt, parsed, bits, total = "<", [], [], 0
    for text in entries:
        index, sub = parse_entry(text)
        try:
            var = od_variable(od, index, sub)
        except KeyError:
            raise ConfigError(file, key, f"object {index:04X}h:{sub:02X} is not in the EDS"
                              ) from None
        if not var.pdo_mappable:
            raise ConfigError(file, key, f"object {index:04X}h:{sub:02X} ({var.name}) is not "
                              "PDO-mappable in the EDS (PDOMapping=0)")
        ok = _WRITE if rpdo else _READ
        if var.access_type not in ok:
            raise ConfigError(file, key, f"object {index:04X}h:{sub:02X} ({var.name}) must be "
                              f"{'writable' if rpdo else 'readable'} to be mapped (AccessType "
                              f"{'/'.join(ok)}), the EDS has {var.access_type}")
        st = ODVariable.STRUCT_TYPES.get(var.data_type or -1)
        if not isinstance(st, struct.Struct) or st.format[-1] not in "bBhHlLiI":
            raise ConfigError(file, key, f"object {index:04X}h:{sub:02X} ({var.name}) is not "
                              "an 8/16/32-bit integer")
        parsed.append((index, sub))
        bits.append(st.size * 8)
        total += st.size * 8
        fmt += st.format[-1]
    if total > PDO_MAX_BITS:
        raise ConfigError(file, key, f"the mapping needs {total} bits ({total // 8} bytes); "
                          f"a PDO holds {PDO_MAX_BITS} bits (8 bytes)")
    return PdoLayout(tuple(parsed), tuple(bits), struct.Struct(fmt))


def velocity_per_wheel_radps(drive: Cia402DriveConfig, gear_ratio: float) -> dict[str, float]:
    """Drive velocity units per wheel rad/s, wheel sign applied, per side.

    rpm: ``wheel_radps * gear * sign * 60 / (2 pi)``; increments/s:
    ``wheel_radps * gear * sign * increments_per_rev / (2 pi)``.
    """
    per_rev = 60.0 if drive.velocity_unit == "rpm" else float(drive.increments_per_rev or 0)
    k = gear_ratio * per_rev / (2.0 * math.pi)
    return {"left": k * drive.wheel_signs.left, "right": k * drive.wheel_signs.right}


# -- bus load ---------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class BusLoad:
    """The cyclic traffic of two drives and its share of the bus (worst-case stuffing)."""

    bits_per_s: float
    bitrate: int
    rows: tuple[tuple[str, float, int], ...]  # (what, frames/s, dlc)

    @property
    def fraction(self) -> float:
        return self.bits_per_s / self.bitrate


def bus_load(vehicle: VehicleConfig, rpdo: PdoLayout, tpdo1: PdoLayout,
             tpdo2: PdoLayout | None) -> BusLoad:
    """Worst-case bus load of the configured rates at ``can.bitrate``: both drives'
    RPDO1 every motion tick, TPDO1 (and TPDO2) every feedback period (every n-th
    SYNC in cyclic sync velocity), heartbeats, and the SYNC itself."""
    d = vehicle.drive
    assert isinstance(d, Cia402DriveConfig)
    motion_hz = float(vehicle.motion.rate_hz)
    csv = d.mode_of_operation == "cyclic_sync_velocity"
    fb_hz = 1.0 / d.feedback_period_s
    rows = [("RPDO1 (controlword, target velocity)", 2 * motion_hz, rpdo.length),
            ("TPDO1 (statusword, velocity actual)", 2 * fb_hz, tpdo1.length),
            ("heartbeat", 2 / d.heartbeat_period_s, 1)]
    if tpdo2 is not None:
        rows.append(("TPDO2", 2 * fb_hz, tpdo2.length))
    if csv and d.sync_period_s:
        rows.append(("SYNC", 1.0 / d.sync_period_s, 0))
    bits = sum(rate * frame_bits(dlc) for _, rate, dlc in rows)
    return BusLoad(bits, vehicle.can.bitrate, tuple(rows))


@dataclass(frozen=True, slots=True)
class DriveModel:
    """What the protocol needs from the EDS and the vehicle file, checked."""

    eds: Path
    rpdo1: PdoLayout
    tpdo1: PdoLayout
    tpdo2: PdoLayout | None
    load: BusLoad


def drive_model(vehicle: VehicleConfig, vehicle_path: Path | None = None) -> DriveModel:
    """Every load-time check of a CiA 402 vehicle, once.

    Raises:
        ConfigError: naming the vehicle file, the key and why.
    """
    d = vehicle.drive
    assert isinstance(d, Cia402DriveConfig)
    file = str(vehicle_path) if vehicle_path is not None else vehicle.name
    eds = resolve_eds(d.eds_path, vehicle_path)
    od = load_drive_od(eds, d.node_ids.left, file=file, identity=d.identity is not None)
    rpdo = pdo_layout(od, d.pdo.rpdo1, file=file, key="drive.pdo.rpdo1", rpdo=True)
    tpdo1 = pdo_layout(od, d.pdo.tpdo1, file=file, key="drive.pdo.tpdo1")
    tpdo2 = (pdo_layout(od, d.pdo.tpdo2, file=file, key="drive.pdo.tpdo2")
             if d.pdo.tpdo2 else None)
    for layout, key, need in ((rpdo, "drive.pdo.rpdo1", (0x6040, 0x60FF)),
                              (tpdo1, "drive.pdo.tpdo1", (0x6041, 0x606C))):
        for index in need:
            if (index, 0) not in layout.entries:
                raise ConfigError(file, key, f"must map {index:04X}h:00 ({MANDATORY[index]})")
    if d.pdo.tpdo2 and 0x1801 not in od:
        raise ConfigError(file, "drive.pdo.tpdo2", f"EDS {eds.name} has no TPDO2 (1801h)")
    layouts: tuple[tuple[PdoLayout | None, int, str], ...] = (
        (rpdo, 0x1600, "drive.pdo.rpdo1"), (tpdo1, 0x1A00, "drive.pdo.tpdo1"),
        (tpdo2, 0x1A01, "drive.pdo.tpdo2"))
    if 0x1801 in od:
        check_object(od, 0x1801, 1, "TPDO2 COB-ID", _T.UNSIGNED32, "w", eds=eds.name,
                     where=file, key="drive.pdo.tpdo2")
    for lay, mapping, key in layouts:
        for sub in range(1, len(lay.entries) + 1 if lay is not None else 1):
            check_object(od, mapping, sub, f"{key.rsplit('.', 1)[1].upper()} mapping entry "
                         f"{sub}", _T.UNSIGNED32, "w", eds=eds.name, where=file, key=key)
    if 0x60A9 in od:
        unit = od_variable(od, 0x60A9, 0)
        si = unit.value if unit.value is not None else unit.default
        if si is not None and si != _SI_UNITS[d.velocity_unit]:
            raise ConfigError(file, "drive.velocity_unit", f"{d.velocity_unit} disagrees with "
                              f"the EDS's SI unit velocity 60A9h = 0x{si:08X}")
    load = bus_load(vehicle, rpdo, tpdo1, tpdo2)
    if load.fraction > d.bus_load_max:
        raise ConfigError(file, "can.bitrate", f"worst-case bus load {load.fraction:.1%} at "
                          f"{vehicle.can.bitrate} bit/s exceeds drive.bus_load_max "
                          f"{d.bus_load_max:.0%} (raise the bitrate or lower the rates)")
    return DriveModel(eds, rpdo, tpdo1, tpdo2, load)


def check_vehicle(vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
    """Check a CiA 402 vehicle (see :func:`drive_model`); returns it with ``eds_path``
    made absolute, so the file is found from any working directory.

    Raises:
        ConfigError: naming the vehicle file, the key and why.
    """
    model = drive_model(vehicle, vehicle_path)
    drive = vehicle.drive.model_copy(update={"eds_path": str(model.eds)})
    return vehicle.model_copy(update={"drive": drive})


__all__ = ["IDENTITY", "MANDATORY", "NEEDED", "BusLoad", "DriveModel", "PdoLayout", "bus_load",
           "check_object", "check_vehicle", "drive_model", "load_drive_od", "pdo_layout",
           "resolve_eds", "velocity_per_wheel_radps"]
