"""Bad CiA 402 vehicle files are refused at load with one line naming the file,
the key (or object) and why: an EDS that does not parse or cannot be read, a missing
object, an object the master uses with the wrong access or data type, a mapped object
that is not PDO-mappable, a PDO mapping over 8 bytes, a node id clash, a bus load over
the bound, a velocity unit the EDS contradicts. ``hil run`` exits 2 on each."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from firmware_bridge.can.busload import frame_bits
from firmware_bridge.can.cia402.od import bus_load, drive_model
from firmware_bridge.config import VEHICLE_DIR, load_vehicle
from firmware_bridge.errors import ConfigError

EDS = VEHICLE_DIR.parent / "can" / "cia402" / "generic_velocity_drive.eds"
BASE = yaml.safe_load((VEHICLE_DIR / "qolo_cia402.yaml").read_text())


def _write(tmp: Path, mutate) -> Path:  # type: ignore[no-untyped-def]
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["nominal_profile"] = str(VEHICLE_DIR / "qolo_cia402_nominal.yaml")
    data["drive"]["eds_path"] = str(EDS)
    mutate(data)
    p = tmp / "vehicle.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _eds_without(tmp: Path, index: str) -> Path:
    text = EDS.read_text()
    text = re.sub(rf"\[{index}\]\n(?:[^\[]*\n)", "", text)
    text = re.sub(rf"^\d+=0x{index}\n", "", text, flags=re.MULTILINE)
    p = tmp / f"no_{index}.eds"
    p.write_text(text)
    return p


def test_shipped_vehicle_loads_and_fits_the_bus() -> None:
    v = load_vehicle("qolo_cia402")
    assert Path(v.drive.eds_path).is_absolute() and Path(v.drive.eds_path).is_file()
    m = drive_model(v)
    # restated: 2 x 500 RPDO (6 B), 2 x 100 TPDO1 (6 B) and TPDO2 (4 B), 2 x 10 heartbeats
    bits = 1000 * (47 + 48 + 81 // 4) + 200 * (47 + 48 + 81 // 4) + 200 * (47 + 32 + 65 // 4) \
        + 20 * (47 + 8 + 41 // 4)
    assert m.load.bits_per_s == bits and m.load.bitrate == 1_000_000
    assert m.load.fraction < 0.35


def test_worst_case_frame_bits() -> None:
    # Davis et al.: 8-byte standard frame with worst-case stuffing = 135 bits
    assert frame_bits(8) == 135 and frame_bits(0) == 55


def _refused(tmp: Path, mutate, pattern: str) -> str:  # type: ignore[no-untyped-def]
    path = _write(tmp, mutate)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    text = str(err.value)
    assert "\n" not in text and str(path) in text
    assert re.search(pattern, text), text
    return text


def test_eds_that_does_not_parse(tmp_path: Path) -> None:
    bad = tmp_path / "garbage.eds"
    bad.write_text("[1000]\nParameterName=Device type\nObjectType=0x7\nDataType=zz\n[[[\n")

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(bad)
    _refused(tmp_path, mutate, r"drive\.eds_path: EDS .*garbage\.eds does not parse")


def test_missing_eds_file(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(tmp_path / "nope.eds")
    _refused(tmp_path, mutate, r"drive\.eds_path: EDS file .*nope\.eds not found")


@pytest.mark.parametrize("index,name", [("6040", "Controlword"), ("6041", "Statusword"),
                                        ("60FF", "Target velocity"),
                                        ("606C", "Velocity actual value")])
def test_missing_mandatory_object(tmp_path: Path, index: str, name: str) -> None:
    eds = _eds_without(tmp_path, index)

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(eds)
    _refused(tmp_path, mutate, rf"drive\.eds_path: EDS no_{index}\.eds lacks the mandatory "
             rf"object {index}h \({name}\)")


def _eds_with(tmp: Path, index: str, key: str, value: str) -> Path:
    """The shipped EDS with one key of one object's section changed."""
    text = EDS.read_text()
    head = text.index(f"[{index}]\n")
    end = text.index("\n\n", head)
    section = re.sub(rf"^{key}=.*$", f"{key}={value}", text[head:end], flags=re.MULTILINE)
    p = tmp / f"{index}_{key}.eds"
    p.write_text(text[:head] + section + text[end:])
    return p


#: (object, EDS key, value, what the one line says): every object the master uses must
#: be present, accessible as it is used and of the data type CiA 301/402 give it
EDS_REFUSALS = [
    ("6041", "AccessType", "wo", (r"object 6041h:00 \(Statusword\) must be readable "
     r"\(AccessType ro/rw/rwr/rww/const\), is wo")),
    ("6040", "AccessType", "ro", (r"object 6040h:00 \(Controlword\) must be writable "
     r"\(AccessType rw/wo/rwr/rww\), is ro")),
    ("60FF", "DataType", "0x0003", (r"object 60FFh:00 \(Target velocity\) must be INTEGER32 "
     r"\(DataType 0x0004\), is INTEGER16 \(DataType 0x0003\)")),
    ("6061", "DataType", "0x0005", (r"object 6061h:00 \(Modes of operation display\) must be "
     r"INTEGER8")),
    ("1017", "AccessType", "ro", (r"object 1017h:00 \(Producer heartbeat time\) must be "
     r"writable")),
]


@pytest.mark.parametrize("index,key,value,pattern", EDS_REFUSALS)
def test_eds_object_with_the_wrong_access_or_type(tmp_path: Path, index: str, key: str,
                                                  value: str, pattern: str) -> None:
    eds = _eds_with(tmp_path, index, key, value)

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(eds)
    _refused(tmp_path, mutate, r"drive\.eds_path: EDS " + re.escape(eds.name) + ": " + pattern)


def test_mapped_object_not_pdo_mappable(tmp_path: Path) -> None:
    eds = _eds_with(tmp_path, "606C", "PDOMapping", "0")

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(eds)
    _refused(tmp_path, mutate, r"drive\.pdo\.tpdo1: object 606Ch:00 \(Velocity actual value\) "
             r"is not PDO-mappable in the EDS \(PDOMapping=0\)")


def test_rpdo_maps_a_read_only_object(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["pdo"]["rpdo1"] = ["6040:00", "60FF:00", "6041:00"]
    _refused(tmp_path, mutate, r"drive\.pdo\.rpdo1: object 6041h:00 \(Statusword\) must be "
             r"writable to be mapped")


def test_identity_needs_1018h_in_the_eds(tmp_path: Path) -> None:
    eds = _eds_with(tmp_path, "1018sub2", "DataType", "0x0006")

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(eds)
        d["drive"]["identity"] = {"vendor_id": 0, "product_code": 0x402}
    _refused(tmp_path, mutate, r"drive\.identity: EDS .*: object 1018h:02 \(Product code\) "
             r"must be UNSIGNED32")
    ok = _write(tmp_path, lambda d: d["drive"].update(identity={"vendor_id": 0,
                                                              "product_code": 0x402}))
    assert load_vehicle(ok).drive.identity.product_code == 0x402  # type: ignore[union-attr]


def test_unreadable_eds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    locked = tmp_path / "locked.eds"
    locked.write_text(EDS.read_text())
    real_open = Path.open

    def deny(self: Path, *a, **k):  # type: ignore[no-untyped-def]
        if self == locked:
            raise PermissionError(13, "Permission denied")
        return real_open(self, *a, **k)
    monkeypatch.setattr(Path, "open", deny)   # root reads any file: refuse it here

    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["eds_path"] = str(locked)
    _refused(tmp_path, mutate, r"drive\.eds_path: EDS file .*locked\.eds cannot be read: "
             r"Permission denied")


def test_hil_run_refuses_a_bad_eds_with_one_line(tmp_path: Path) -> None:
    eds = _eds_with(tmp_path, "6041", "AccessType", "wo")
    vpath = _write(tmp_path, lambda d: d["drive"].update(eds_path=str(eds)))
    scn = tmp_path / "s.yaml"
    scn.write_text(f"description: x\nvehicle: {vpath}\nduration_s: 1\n"
                   "input:\n  - {t_s: 0, posture: neutral}\n")
    r = subprocess.run([sys.executable, "-m", "hil.cli.main", "run", str(scn), "--out",
                        str(tmp_path / "out"), "--no-trace"], capture_output=True, text=True,
                       timeout=120, check=False)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "6041h:00 (Statusword) must be readable" in lines[0]
    assert "Traceback" not in r.stderr


def test_pdo_mapping_over_8_bytes(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["pdo"]["tpdo1"] = ["6041:00", "606C:00", "6064:00"]
    _refused(tmp_path, mutate, r"drive\.pdo\.tpdo1: the mapping needs 80 bits \(10 bytes\); "
             r"a PDO holds 64 bits")


def test_mapping_without_the_mandatory_objects(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["pdo"]["rpdo1"] = ["6040:00"]
    _refused(tmp_path, mutate, r"drive\.pdo\.rpdo1: must map 60FFh:00 \(Target velocity\)")


def test_node_id_clash(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["node_ids"] = {"left": 3, "right": 3}
    _refused(tmp_path, mutate, r"drive.*node id clash, left and right are both 3")


def test_node_id_out_of_range(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["node_ids"] = {"left": 0, "right": 3}
    _refused(tmp_path, mutate, r"node_ids\.left must be in 1\.\.127")


def test_bus_load_over_the_bound(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["can"]["bitrate"] = 250_000
    # refused when the vehicle file is validated, by the budget that includes the
    # controller's status frames (every PDO counted at DLC 8, the worst case: 80.2 %);
    # the drive's own figure with the EDS's exact PDO lengths is pinned below
    text = _refused(tmp_path, mutate, r"status\.period_ns: the bus load with the status frames "
                    r"\(period 20000000 ns, event frames at most every 40000000 ns\) would be "
                    r"80\.2% at 250000 bit/s \(worst-case stuffing\), over status\.bus_load_max 35%")
    assert ":" in text.split("status.period_ns")[0]  # file:line


def test_velocity_unit_against_the_eds(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["velocity_unit"] = "increments_per_s"
        d["drive"]["increments_per_rev"] = 4096
    _refused(tmp_path, mutate, r"drive\.velocity_unit: increments_per_s disagrees with the "
             r"EDS's SI unit velocity 60A9h = 0x00B44700")


def test_wrong_protocol_key(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["firmwre"] = "0.5"
    _refused(tmp_path, mutate, r"drive\.cia402\.firmwre|firmwre")


def test_cyclic_sync_needs_a_sync_period(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["mode_of_operation"] = "cyclic_sync_velocity"
    _refused(tmp_path, mutate, r"sync_period_s is required for cyclic_sync_velocity")


def test_cyclic_sync_load_counts_the_sync(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["mode_of_operation"] = "cyclic_sync_velocity"
        d["drive"]["sync_period_s"] = 0.002   # TPDOs every 5th SYNC (10 ms)
    v = load_vehicle(_write(tmp_path, mutate))
    m = drive_model(v)
    assert [r[0] for r in m.load.rows][-1] == "SYNC"
    assert {r[0]: r[1] for r in m.load.rows}["SYNC"] == 500.0
    assert bus_load(v, m.rpdo1, m.tpdo1, m.tpdo2).fraction == m.load.fraction
    assert m.load.bits_per_s == 158_300 + 500 * 55   # the profile velocity load plus SYNC


def test_cyclic_sync_feedback_on_every_sync_is_over_the_bound(tmp_path: Path) -> None:
    """The trade-off: feedback on every 2 ms SYNC (with position) needs 35.4 %."""
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["mode_of_operation"] = "cyclic_sync_velocity"
        d["drive"]["sync_period_s"] = 0.002
        d["drive"]["feedback_period_s"] = 0.002
    _refused(tmp_path, mutate, r"bus load with the status frames .* would be 44\.4% at 1000000")
    # the drive's own figure, exact PDO lengths, no status frame: 35.4 %, also over 35 %
    v = load_vehicle("qolo_cia402")
    d = v.drive.model_copy(update={"mode_of_operation": "cyclic_sync_velocity",
                                   "sync_period_s": 0.002, "feedback_period_s": 0.002})
    m = drive_model(v)
    load = bus_load(v.model_copy(update={"drive": d}), m.rpdo1, m.tpdo1, m.tpdo2)
    assert round(load.fraction * 100, 1) == 35.4


def test_hil_run_exits_2_with_one_line(tmp_path: Path) -> None:
    def mutate(d):  # type: ignore[no-untyped-def]
        d["drive"]["node_ids"] = {"left": 5, "right": 5}
    vpath = _write(tmp_path, mutate)
    scn = tmp_path / "s.yaml"
    scn.write_text(f"description: x\nvehicle: {vpath}\nduration_s: 1\n"
                   "input:\n  - {t_s: 0, posture: neutral}\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hil.cli.main", "run", str(scn), "--out", str(out),
                        "--no-trace"], capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "node id clash" in lines[0] and "Traceback" not in r.stderr


def test_cia402_fault_kinds_load_and_are_refused_on_an_odrive(tmp_path: Path) -> None:
    from hil.scenario.faults import CIA402_FAULT_KINDS
    from hil.scenario.load import load_scenario
    faults = ("faults:\n  - {t_s: 0, kind: drive_stays_disabled, side: left}\n"
              "  - {t_s: 0, kind: drive_sdo_abort, side: right, index: 0x6060}\n"
              "  - {t_s: 1, kind: drive_emcy, side: left, emcy_code: 0x2310}\n"
              "  - {t_s: 1.5, kind: drive_heartbeat_stop, side: right}\n"
              "  - {t_s: 0, kind: drive_wrong_mode, side: left, mode: 1}\n"
              "  - {t_s: 1, kind: drive_rpdo_timeout, side: right}\n"
              "  - {t_s: 1, kind: drive_nmt_reset, side: left, command: reset_node}\n")
    body = "description: x\nduration_s: 2\ninput:\n  - {t_s: 0, posture: neutral}\n" + faults
    good = tmp_path / "good.yaml"
    good.write_text("vehicle: qolo_cia402\n" + body)
    assert {f.kind for f in load_scenario(good).faults} == set(CIA402_FAULT_KINDS)
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: qolo\n" + body)
    with pytest.raises(ConfigError, match=r"bad\.yaml:\d+: faults\[0\]\.kind: a CiA 402 fault; "
                       r"vehicle 'qolo' has drive.protocol odrive_can_simple"):
        load_scenario(bad)


def test_cia402_scenario_refusals(tmp_path: Path) -> None:
    """A start-up fault at any time but 0, and an ODrive Axis_Error code on a CiA 402
    vehicle (its drive_error is an EMCY; drive_emcy names one): one line each."""
    from hil.scenario.faults import drive_sim_fault
    from hil.scenario.load import load_scenario
    head = ("vehicle: qolo_cia402\ndescription: x\nduration_s: 2\n"
            "input:\n  - {t_s: 0, posture: neutral}\nfaults:\n")
    late = tmp_path / "late.yaml"
    late.write_text(head + "  - {t_s: 1, kind: drive_stays_disabled, side: left}\n")
    with pytest.raises(ConfigError, match=r"late\.yaml:\d+: faults\[0\]\.t_s: 0: "
                       r"drive_stays_disabled acts at the drives' start-up"):
        load_scenario(late)
    coded = tmp_path / "coded.yaml"
    coded.write_text(head + "  - {t_s: 1, kind: drive_error, side: left, code: DRV_FAULT}\n")
    with pytest.raises(ConfigError, match=r"coded\.yaml:\d+: faults\[0\]\.code: an ODrive "
                       r"Axis_Error name, but vehicle 'qolo_cia402' has drive.protocol cia402"):
        load_scenario(coded)
    plain = tmp_path / "plain.yaml"
    plain.write_text(head + "  - {t_s: 1, kind: drive_error, side: left}\n")
    f = load_scenario(plain).faults[0]
    assert drive_sim_fault(f, None) == ("error", "left", {})  # type: ignore[arg-type]
