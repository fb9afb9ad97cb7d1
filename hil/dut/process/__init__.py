"""``hil run --dut process``: the controller as its own process, observed on the bus.

For one scenario: ``qolo-controller --adc inject`` is started as a subprocess on a
``udp_multicast`` bus of its own (a fresh group and port), the two drives are
simulated here (:func:`hil.sim.registry.make_sim_pair`, wall clock), the scenario's
ADC samples (the same stimulus as the in-process rig, :func:`hil.scenario.stimulus.build_stimulus`)
are sent to the controller's injection port at their wall-clock times, and the
controller is observed only through the bus (:class:`~hil.dut.bus_observer.BusObserver`).
The observations become the run's signal table (docs/observing.md says which
columns are observed and which are the bench's own); the always-on checks and the
scenario's expectations judge it as in-process runs are judged.

Scenario time 0 is the controller's first frame on the bus (its first motion
tick); until then the stimulus' first sample is sent. Times are the kernel's
receive timestamps of the frames (``SO_TIMESTAMPNS``), so the bench's own
scheduling does not blur the controller's tick boundaries.

Not observable, so not judged here: ``v_ref``/``ω_ref`` (``gate.v_ref`` is
``not_run``) and the golden command stream (wall clock is not repeatable).
``cycle.jitter`` is judged from the receive times of the command frames
(:mod:`hil.checks.observed_cycle`). :class:`DutSetup` says which bus and whether the
drives are simulated here (``hil run``) or external (``hil bench --dut process``,
:mod:`hil.run.bench_process`).

Process mode observes ODrive CAN Simple traffic only (the bus observer's frames);
a scenario of another drive protocol is refused in one line (:func:`process_unsupported`).

The package, by job: :mod:`~hil.dut.process.setup` (refusals, :class:`DutSetup`),
:mod:`~hil.dut.process.observation` (the bench side in wall-clock time),
:mod:`~hil.dut.process.table` (the observed signal table),
:mod:`~hil.dut.process.result` (checks, result), :mod:`~hil.dut.process.trace`.
"""

from __future__ import annotations

from hil.dut.process.observation import ProcessRun, socket_drops
from hil.dut.process.result import (
    ObservedRun,
    finish_process_result,
    observe_process,
    process_checks,
    run_scenario_process,
)
from hil.dut.process.setup import (
    DutSetup,
    external_program_unsupported,
    external_unsupported,
    process_unsupported,
    write_vehicle_file,
)
from hil.dut.process.table import NOT_OBSERVABLE
from hil.dut.process.trace import write_observed_trace

__all__ = ["NOT_OBSERVABLE", "DutSetup", "ObservedRun", "ProcessRun",
           "external_program_unsupported", "external_unsupported",
           "finish_process_result", "observe_process", "process_checks", "process_unsupported",
           "run_scenario_process", "socket_drops", "write_observed_trace", "write_vehicle_file"]
