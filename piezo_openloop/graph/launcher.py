"""Run the node graph as a launch file would: every node its own process (or all of
them in one process with ``single_process``), over real DDS on loopback, recorded to a
bag.  No rclpy import here: nodes are child processes.

Order: recorder, plant, driver, stages, and the reference generator last; the generator
starts publishing once its subscribers match and exits when every sample has come back
as displacement; then the other nodes are stopped together (signalled from upstream
to downstream, the recorder last), each draining until the end-of-stream came through
and flushing what it published; the recorder finalizes the bag (SIGINT, then SIGTERM,
then SIGKILL).  The same happens when the launcher is
interrupted (Ctrl-C, SIGTERM, SIGHUP: :func:`piezo_openloop.graph.procs.signals_interrupt`
in the CLI); the nodes die with the launcher if it is killed, and the domain lease is
held by every node process until the last is gone.

The actuator driver is a managed (lifecycle) node: with every node its own process it
starts with ``autostart: false`` and a lifecycle manager process
(:data:`MANAGER`, ``python -m piezo_openloop.nodes.lifecycle_manager``) configures and
activates it over its lifecycle services (the generator starts only once it is active),
and at the stop, right after the generator, deactivates it and shuts it down.  With
``single_process`` the driver configures and activates itself (``autostart``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from piezo_openloop.core.reference import sample_count
from piezo_openloop.errors import GraphError
from piezo_openloop.graph.procs import start_process, stop_all
from piezo_openloop.graph.rosenv import LOCALHOST_ENV, DomainLease, lease_for_environment
from piezo_openloop.graph.runconfig import RunParams, run_params_yaml
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import CLOSED_LOOP, NODES, OPEN_LOOP, stop_order

#: the process that drives the actuator driver's lifecycle transitions in ``run``
MANAGER = "lifecycle_manager"


@dataclass
class GraphResult:
    bag: Path
    log_dir: Path
    statuses: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0


def ros_child_env(lease: DomainLease | None) -> dict[str, str]:
    """The environment for node processes: loopback discovery, a private domain id."""
    env = dict(os.environ)
    env.update(LOCALHOST_ENV)
    if lease is not None:
        env["ROS_DOMAIN_ID"] = str(lease.domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def start_names(run: RunParams) -> list[str]:
    """The run's nodes in start order (:func:`piezo_openloop.registry.start_order`)."""
    return sorted(run, key=lambda name: NODES[name].start_rank)


def run_graph(
    run: RunParams,
    bag: str | Path,
    scenario_name: str = "",
    storage: str = "mcap",
    single_process: bool = False,
    log_dir: str | Path | None = None,
    timeout_s: float | None = None,
) -> GraphResult:
    """Run the resolved configuration through the node graph into ``bag``."""
    prepared = prepare_graph(run, bag, scenario_name, storage, log_dir, timeout_s, single_process)
    graph = GraphProcesses(prepared, single_process)
    try:
        graph.start()
        graph.wait()
    finally:
        graph.stop()
    graph.check_statuses()
    return graph.result


@dataclass
class PreparedGraph:
    """A run made ready for its node processes: ``run`` as the nodes get it (the bag,
    the run-information record, the generator's graph; :func:`prepare_graph`), written
    to ``params_file`` in ``log_dir``; ``timeout_s`` bounds the whole run (s);
    ``managed``: the driver waits for the lifecycle manager (:data:`MANAGER`)."""

    run: RunParams
    bag: Path
    log_dir: Path
    params_file: Path
    timeout_s: float
    managed: bool = False


def prepare_graph(
    run: RunParams,
    bag: str | Path,
    scenario_name: str = "",
    storage: str = "mcap",
    log_dir: str | Path | None = None,
    timeout_s: float | None = None,
    single_process: bool = False,
) -> PreparedGraph:
    """Check ``run`` and write its params file: what :func:`run_graph` starts from
    (``single_process``: the driver activates itself; else the manager does)."""
    from piezo_openloop.graph.preflight import check_run, protection_warnings

    check_run(run)  # a bad value is refused here, by name, before any bag exists
    for warning in protection_warnings(run):
        print(f"warning: {warning}", file=sys.stderr)
    bag = Path(bag)
    if bag.exists():
        raise GraphError(f"{bag}: the bag folder exists already; choose a new --bag")
    log_dir = Path(log_dir) if log_dir else bag.parent / f"{bag.name}_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    run = {node: dict(params) for node, params in run.items()}
    rec = run["recorder"]
    rec["bag_path"] = str(bag)
    rec["storage"] = storage
    rec["scenario_name"] = scenario_name
    # a lab's hardware graph has no plant_simulator: '' in the run-info record
    rec["plant_preset"] = run["plant_simulator"]["preset"] if "plant_simulator" in run else ""
    gen = run["reference_generator"]
    gen["wait_for_subscribers"] = max(gen["wait_for_subscribers"], 2)  # shaper + recorder
    gen["graph"] = CLOSED_LOOP if "pi_controller" in run else OPEN_LOOP
    relax_lockstep_watchdog(run)
    managed = not single_process and "actuator_driver" in run
    if managed:
        run["actuator_driver"]["autostart"] = False  # the lifecycle manager brings it up
    rec["config_snapshot"] = ""  # the snapshot is the run without itself
    rec["config_snapshot"] = run_params_yaml(run)
    params_file = log_dir / "run_params.yaml"
    params_file.write_text(run_params_yaml(run), encoding="utf-8")

    n = sample_count(subtree(gen, "scenario"), gen["sample_rate_hz"])
    duration = n / gen["sample_rate_hz"]
    if timeout_s is None:
        timeout_s = 60.0 + (duration if gen["pacing"] == "realtime" else 0.0) + n / 200.0
        timeout_s += gen["start_timeout_s"]
    return PreparedGraph(run, bag, log_dir, params_file, timeout_s, managed)


class GraphProcesses:
    """The node processes of a prepared run: :meth:`start` (all of the run's nodes, or
    ``names``, in start order), :meth:`wait` for the generator, :meth:`stop` (stop
    order, always call it: ``finally``), :meth:`check_statuses`.  The domain lease is
    taken at :meth:`start` and released at :meth:`stop`."""

    def __init__(
        self,
        prepared: PreparedGraph,
        single_process: bool = False,
        names: Sequence[str] | None = None,
    ) -> None:
        self.prepared = prepared
        self.single_process = single_process
        self.names = start_names(prepared.run) if names is None else list(names)
        self.procs: dict[str, subprocess.Popen] = {}
        self.result = GraphResult(bag=prepared.bag, log_dir=prepared.log_dir)
        self._lease: DomainLease | None = None
        self._env: dict[str, str] | None = None
        self._t_start = 0.0

    def start(self) -> None:
        """Take the domain lease and start the nodes (GraphError if the domain is taken)."""
        try:
            self._lease = lease_for_environment()
        except RuntimeError as exc:
            raise GraphError(str(exc)) from None
        self._env = ros_child_env(self._lease)
        self._t_start = time.monotonic()
        if self.single_process:
            self.procs["graph"] = self._start(["all", ",".join(self.names)], "graph")
            return
        for name in self.names:
            self.start_node(name)
            time.sleep(0.05)

    def start_node(self, name: str) -> subprocess.Popen:
        """Start node ``name`` of the run (after :meth:`start`), log ``<name>.log``."""
        if self._env is None:
            raise RuntimeError("start() first")
        self.procs[name] = self._start([name], name)
        if name == "actuator_driver" and self.prepared.managed:
            gen = self.prepared.run.get("reference_generator", {})
            timeout = float(gen.get("start_timeout_s", 120.0))
            self.procs[MANAGER] = self._start([], MANAGER, manager_command(timeout))
        return self.procs[name]

    def _start(self, args: list[str], log: str, cmd: list[str] | None = None) -> subprocess.Popen:
        if cmd is None:
            cmd = [sys.executable, "-m", "piezo_openloop.nodes", *args, "--ros-args"]
            cmd += ["--params-file", str(self.prepared.params_file)]
        keep_fds = () if self._lease is None else (self._lease.fileno(),)
        assert self._env is not None
        return start_process(cmd, self._env, self.prepared.log_dir / f"{log}.log", keep_fds)

    def wait(self) -> None:
        """Until the generator exits with 0; GraphError when it fails, another node
        exits first, or the run outlasts ``timeout_s``."""
        log_dir = self.prepared.log_dir
        name = "graph" if self.single_process else "reference_generator"
        generator = self.procs[name]
        status = None
        deadline = time.monotonic() + self.prepared.timeout_s
        while time.monotonic() < deadline:
            status = generator.poll()
            if status is not None:
                break
            for other, proc in self.procs.items():
                if proc is not generator and proc.poll() is not None:
                    raise GraphError(_failure(other, proc.returncode, log_dir))
            time.sleep(0.1)
        if status is None:
            timeout_s = self.prepared.timeout_s
            raise GraphError(f"the run did not finish within {timeout_s:.0f} s; logs in {log_dir}")
        if status != 0:
            raise GraphError(_failure(name, status, log_dir))

    def stop(self) -> dict[str, int]:
        """Stop every node.  The generator and the driver's lifecycle manager first, one
        after the other (the manager deactivates and shuts down the driver before the
        driver is stopped); then the others together, signalled upstream first and the
        recorder last: each drains until the end-of-stream came through (the recorder:
        on every topic that carried samples) and flushes what it published, acknowledged
        by the recorder, as it exits (nodes/common.py); the recorder then finalizes the
        bag.  An interruption meanwhile does not cut this short (stop_all).  Idempotent."""
        procs = self.procs
        order = list(procs) if self.single_process else stop_names(list(procs))
        try:
            pending = {name: procs[name] for name in order if name not in self.result.statuses}
            first = [n for n in pending if n in ("reference_generator", MANAGER)]
            rest = {n: p for n, p in pending.items() if n not in first}
            groups = [{n: pending[n]} for n in first] + ([rest] if rest else [])
            self.result.statuses.update(stop_all(groups))
        finally:
            if self._lease is not None:
                self._lease.release()
                self._lease = None
            self.result.wall_s = time.monotonic() - self._t_start
        return self.result.statuses

    def check_statuses(self) -> None:
        """GraphError naming the first node that exited with another status than 0 or
        -2 (SIGINT)."""
        bad = {k: v for k, v in self.result.statuses.items() if v not in (0, -2)}
        if bad:
            name, code = next(iter(bad.items()))
            raise GraphError(_failure(name, code, self.prepared.log_dir))


def manager_command(timeout_s: float) -> list[str]:
    """The lifecycle manager of the actuator driver (same interpreter, same package)."""
    return [
        sys.executable,
        "-m",
        "piezo_openloop.nodes.lifecycle_manager",
        "--timeout",
        f"{timeout_s:g}",
    ]


def stop_names(names: list[str]) -> list[str]:
    """The processes in stop order (:func:`piezo_openloop.registry.stop_order`), the
    lifecycle manager right after the reference generator: once the generator has
    drained (the end-of-stream came back, the driver ramped to safe) the manager
    deactivates the driver and shuts it down, before it is stopped."""
    order = stop_order([n for n in names if n != MANAGER])
    if MANAGER in names:
        at = order.index("reference_generator") + 1 if "reference_generator" in order else 0
        order.insert(at, MANAGER)
    return order


def relax_lockstep_watchdog(run: RunParams) -> None:
    """Lockstep pacing with the simulated plant: the graph sets the pace, so a wall-time
    gap between commands is the machine's load, not a stalled source; the driver's
    watchdog then waits as long as the generator does (``completion_timeout_s``) before
    it ramps.  (A trip that happens anyway is an event and fails the run: it never mixes
    into the samples.)  Realtime pacing and hardware keep the configured watchdog."""
    gen, drv = run["reference_generator"], run.get("actuator_driver")
    if gen["pacing"] != "lockstep" or drv is None or "plant_simulator" not in run:
        return
    if 0.0 < drv["watchdog_timeout_s"] < gen["completion_timeout_s"]:
        drv["watchdog_timeout_s"] = gen["completion_timeout_s"]


def _failure(name: str, status: int, log_dir: Path) -> str:
    log = log_dir / f"{name}.log"
    tail = ""
    if log.is_file():
        lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        tail = f": {lines[-1]}" if lines else ""
    return f"node {name} exited with status {status}{tail} (log: {log})"


__all__ = [
    "MANAGER",
    "GraphError",
    "GraphProcesses",
    "GraphResult",
    "PreparedGraph",
    "prepare_graph",
    "run_graph",
    "start_names",
    "stop_names",
]
