"""A scenario's drive faults as the drive simulator's timed faults
(:class:`hil.sim.faults.TimedFault`), for every runner of a scenario (in-process rig,
process mode)."""

from __future__ import annotations

from firmware_bridge.config import VehicleConfig
from hil.scenario import faults as sf
from hil.scenario import schema as sc
from hil.sim.faults import TimedFault
from hil.sim.odrive import odrive_firmware


def sim_fault(f: sf.DriveFault, vehicle: VehicleConfig) -> TimedFault:
    """The simulator's fault for one of a scenario's drive faults on ``vehicle``
    (an ODrive's ``drive_error`` names its bits per ``drive.firmware``), labelled
    with the scenario's kind."""
    kind, side, params = sf.drive_sim_fault(f, odrive_firmware(vehicle))
    return TimedFault(f.t_s, f.until_s, f.kind, kind, side, params)


def sim_faults(scn: sc.Scenario, vehicle: VehicleConfig) -> list[TimedFault]:
    """Every drive fault of ``scn`` (not the sensor faults, not a fault of the link:
    a CAN send failure, a rogue sender; not a fault at the ADC's pins), in the
    scenario's order."""
    return [sim_fault(f, vehicle) for f in scn.faults
            if not isinstance(f, (*sf.SENSOR_FAULTS, *sf.LINK_FAULTS, *sf.PIN_FAULTS))]


__all__ = ["sim_fault", "sim_faults"]
