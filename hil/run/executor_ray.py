"""The Ray executor (the optional ``qolo-hil[cluster]`` extra): scenarios as Ray tasks.

With no address, an embedded local instance is started with ``num_cpus``
CPUs (one task per CPU at a time) and shut down on :meth:`RayExecutor.close`;
with one (``auto``, ``ray://HOST:PORT`` or ``HOST:PORT``) the executor
connects to that cluster, after checking that it answers. An instance already
initialised in this process (a test session's) is used as it is and left
running.

What travels: each task carries its scenario file and every file it refers
to that is not part of the installed package (vehicle and profile files given
as paths, a replay recording, the golden reference), each distinct content put
in the object store once (a campaign's shared vehicle file crosses the network
once per node, not once per task). The worker writes them under a temporary
folder with their relative layout, runs the scenario there and, on a cluster,
sends its outputs (signals.csv, CAN log, trace) back as bytes; on the embedded
local instance, which shares this machine's disk, it writes them straight
into the run folder. Nodes need qolo-hil installed (the same version).

Ctrl-C cancels the outstanding tasks (``ray.cancel``: a running scenario gets
KeyboardInterrupt and writes what it recorded on its worker) and the outcome
holds what finished, with ``interrupted`` set.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import ray

import firmware_bridge
from firmware_bridge.errors import ConfigError, QoloError
from firmware_bridge.rt import StopRequest
from hil.checks.golden import golden_path
from hil.outputs.report import ScenarioResult
from hil.run.executors import ExecOutcome, Executor, ExecutorInfo, Progress, Task
from hil.run.runner import RunOptions, run_scenario_file
from hil.scenario.load import load_scenario

#: object store of the embedded local instance, bytes (Ray's own minimum is 75 MiB)
LOCAL_OBJECT_STORE_BYTES = 256 * 1024 * 1024
#: how long to wait for a cluster address to answer (TCP connect), s
CONNECT_TIMEOUT_S = 5.0
#: how often the driver wakes up while waiting for results, s (Ctrl-C is seen at once anyway)
_WAIT_S = 0.5
_PACKAGE_DIRS = (Path(firmware_bridge.__file__).resolve().parent,)


def scenario_files(path: Path) -> list[Path]:
    """The files a scenario needs that are not in the installed package: itself, its
    golden reference, and the vehicle, profile, recording and checks vehicle it names.

    Raises:
        ConfigError: the scenario is invalid.
    """
    scn = load_scenario(path)
    r = scn.resolved
    files = [r.file, golden_path(r.file)]
    for vp in (r.vehicle_path, r.checks_vehicle_path):
        if vp is not None:
            files.append(vp)
    for extra in (r.profile_path, r.replay_path):
        if extra is not None:
            files.append(extra)
    out: list[Path] = []
    for f in files:
        rf = Path(f).resolve()
        if not rf.is_file() or any(rf.is_relative_to(d) for d in _PACKAGE_DIRS):
            continue
        if rf not in out:
            out.append(rf)
    return out


def _bundle(path: Path, store: dict[str, Any]) -> tuple[str, list[tuple[str, Any]]]:
    """(scenario path relative to the bundle root, [(relative path, object ref)])."""
    files = scenario_files(path)
    root = Path(os.path.commonpath([str(f.parent) for f in files]))
    refs = []
    for f in files:
        data = f.read_bytes()
        key = hashlib.sha256(data).hexdigest()
        if key not in store:
            store[key] = ray.put(data)
        refs.append((str(f.relative_to(root)), store[key]))
    return str(Path(path).resolve().relative_to(root)), refs


def _collect(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@ray.remote(num_cpus=1, max_retries=0)
def _run_remote(scenario_rel: str, files: list[tuple[str, Any]], opts: RunOptions,
                out_dir: str | None) -> tuple[ScenarioResult, dict[str, bytes] | None, str]:
    """On a worker: materialise the files, run, and return (result, outputs or None, tmp out)."""
    work = Path(tempfile.mkdtemp(prefix="qolo-hil-"))
    try:
        contents = ray.get([ref for _, ref in files])
        for (rel, _), data in zip(files, contents, strict=True):
            dest = work / "in" / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
        out = Path(out_dir) if out_dir is not None else work / "out"
        res = run_scenario_file(work / "in" / scenario_rel, out, opts)
        outputs = None if out_dir is not None else _collect(out)
        return res, outputs, str(out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _check_address(address: str) -> str:
    """``auto`` as is; ``ray://HOST:PORT`` / ``HOST:PORT`` after a TCP connect answers.

    Raises:
        ConfigError: not of that form, or nothing answers there.
    """
    if address == "auto":
        return address
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError("--address", address, "expected auto, ray://HOST:PORT or HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        raise ConfigError("--address", address, f"no Ray cluster answers there "
                          f"({err.strerror or err})") from None
    return address


class RayExecutor(Executor):
    """Scenarios as Ray tasks, on an embedded local instance or a cluster."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int = 2) -> None:
        """Connect (or start the embedded instance) now, so a bad address fails before
        anything runs.

        Raises:
            ConfigError: a bad address, or Ray cannot start or connect.
        """
        self.address = address
        self.num_cpus = num_cpus
        self._owned = False
        self._cpus: float | None = None
        if ray.is_initialized():
            self._cpus = ray.cluster_resources().get("CPU")
            return
        try:
            if address is None:
                ray.init(num_cpus=num_cpus, object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                         include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
            else:
                ray.init(address=_check_address(address), log_to_driver=False,
                         configure_logging=False)
        except QoloError:
            raise
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = address or "an embedded local instance"
            msg = " ".join(str(err).split())[:200]
            raise ConfigError("--address", where, f"cannot start or reach Ray: {msg}") from None
        self._owned = True
        self._cpus = ray.cluster_resources().get("CPU")

    def describe(self) -> ExecutorInfo:
        return {"executor": self.name, "address": self.address or "embedded",
                "cluster_cpus": self._cpus}

    def run(self, tasks: Sequence[Task], opts: RunOptions,
            progress: Progress | None = None) -> ExecOutcome:
        store: dict[str, Any] = {}
        pending: dict[Any, Task] = {}
        outcome = ExecOutcome()
        by_index: dict[int, ScenarioResult] = {}
        stop = StopRequest()   # a flag polled between waits: Ray's waits may swallow an
        try:                   # exception a handler raises inside them (a lost Ctrl-C)
            with stop.installed():
                self._submit_and_collect(tasks, opts, progress, store, pending, by_index,
                                         stop)
        except KeyboardInterrupt:
            outcome.interrupted = True
            outcome.signame = stop.name or "SIGINT"
            for ref in pending:
                ray.cancel(ref)
            for ref, t in pending.items():  # those that finished (not cancelled) meanwhile
                try:
                    done, _ = ray.wait([ref], timeout=0)
                    if done:
                        by_index[t.index] = self._take(ref, t, failed_as_error=False)
                except (ray.exceptions.RayError, KeyboardInterrupt):
                    continue  # cancelled, or interrupted on its worker: did not finish
        order = {t.index: k for k, t in enumerate(tasks)}
        outcome.results = [by_index[i] for i in sorted(by_index, key=order.__getitem__)]
        if not outcome.interrupted and len(outcome.results) < len(tasks):
            outcome.interrupted = True
        return outcome

    def _submit_and_collect(self, tasks: Sequence[Task], opts: RunOptions,
                            progress: Progress | None, store: dict[str, Any],
                            pending: dict[Any, Task], by_index: dict[int, ScenarioResult],
                            stop: StopRequest) -> None:
        """Submit every task, then take results as they come; a stop request (the flag
        ``stop``, checked every :data:`_WAIT_S`) raises KeyboardInterrupt."""
        local = self.address is None
        for t in tasks:
            rel, refs = _bundle(t.path, store)
            ref = _run_remote.remote(rel, refs, opts, str(t.out_dir) if local else None)
            pending[ref] = t
        while pending:
            if stop.requested:
                raise KeyboardInterrupt(stop.name)
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=_WAIT_S)
            for ref in ready:
                t = pending.pop(ref)
                by_index[t.index] = self._take(ref, t)
                if progress:
                    progress(len(by_index), len(tasks), by_index[t.index])

    @staticmethod
    def _take(ref: Any, task: Task, failed_as_error: bool = True) -> ScenarioResult:
        """A finished task's result, its outputs written into the run folder; a failed
        task (its worker died) is an ``error`` result, or raises with
        ``failed_as_error=False``."""
        try:
            res, outputs, tmp_out = ray.get(ref)
        except ray.exceptions.TaskCancelledError:
            raise
        except ray.exceptions.RayError as err:
            if not failed_as_error:
                raise
            return ScenarioResult(name=task.path.stem, file=str(task.path), verdict="error",
                                  error=f"Ray task failed: {err}")
        if outputs is not None:
            for rel, data in outputs.items():
                dest = task.out_dir / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(data)
        moved = {k: str(task.out_dir / Path(v).relative_to(tmp_out))
                 if Path(v).is_relative_to(tmp_out) else v for k, v in res.outputs.items()}
        return replace(res, file=str(task.path), outputs=moved)

    def close(self) -> None:
        if self._owned and ray.is_initialized():
            ray.shutdown()
        self._owned = False


__all__ = ["CONNECT_TIMEOUT_S", "LOCAL_OBJECT_STORE_BYTES", "RayExecutor", "scenario_files"]
