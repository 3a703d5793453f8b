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
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from piezo_openloop.core.reference import sample_count
from piezo_openloop.errors import GraphError
from piezo_openloop.graph.procs import start_process, stop_all
from piezo_openloop.graph.rosenv import LOCALHOST_ENV, DomainLease, lease_for_environment
from piezo_openloop.graph.runconfig import RunParams, run_params_yaml
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import CLOSED_LOOP, NODES, OPEN_LOOP, stop_order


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


def node_command(name: str, params_file: Path) -> list[str]:
    """The same interpreter, the same package: python -m piezo_openloop.nodes NAME."""
    return [
        sys.executable,
        "-m",
        "piezo_openloop.nodes",
        name,
        "--ros-args",
        "--params-file",
        str(params_file),
    ]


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
    rec["config_snapshot"] = ""  # the snapshot is the run without itself
    rec["config_snapshot"] = run_params_yaml(run)
    params_file = log_dir / "run_params.yaml"
    params_file.write_text(run_params_yaml(run), encoding="utf-8")

    n = sample_count(subtree(gen, "scenario"), gen["sample_rate_hz"])
    duration = n / gen["sample_rate_hz"]
    if timeout_s is None:
        timeout_s = 60.0 + (duration if gen["pacing"] == "realtime" else 0.0) + n / 200.0
        timeout_s += gen["start_timeout_s"]

    try:
        lease = lease_for_environment()
    except RuntimeError as exc:
        raise GraphError(str(exc)) from None
    env = ros_child_env(lease)
    keep_fds = () if lease is None else (lease.fileno(),)
    procs = {}
    result = GraphResult(bag=bag, log_dir=log_dir)
    t_start = time.monotonic()
    try:
        if single_process:
            procs["graph"] = start_process(
                [
                    sys.executable,
                    "-m",
                    "piezo_openloop.nodes",
                    "all",
                    ",".join(start_names(run)),
                    "--ros-args",
                    "--params-file",
                    str(params_file),
                ],
                env,
                log_dir / "graph.log",
                pass_fds=keep_fds,
            )
            generator = procs["graph"]
        else:
            for name in start_names(run):
                procs[name] = start_process(
                    node_command(name, params_file),
                    env,
                    log_dir / f"{name}.log",
                    pass_fds=keep_fds,
                )
                time.sleep(0.05)
            generator = procs["reference_generator"]
        status = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            status = generator.poll()
            if status is not None:
                break
            for name, proc in procs.items():
                if proc is not generator and proc.poll() is not None:
                    raise GraphError(_failure(name, proc.returncode, log_dir))
            time.sleep(0.1)
        if status is None:
            raise GraphError(f"the run did not finish within {timeout_s:.0f} s; logs in {log_dir}")
        if status != 0:
            name = "graph" if single_process else "reference_generator"
            raise GraphError(_failure(name, status, log_dir))
    finally:
        # Every node together, signalled upstream first and the recorder last: each
        # drains until the end-of-stream came through (the recorder: on every topic
        # that carried samples) and flushes what it published, acknowledged by the
        # recorder, as it exits (nodes/common.py); the recorder then finalizes the bag.
        # An interruption meanwhile does not cut this short (stop_all).
        order = stop_order(list(procs)) if not single_process else list(procs)
        try:
            result.statuses.update(stop_all([{name: procs[name] for name in order}]))
        finally:
            if lease is not None:
                lease.release()
            result.wall_s = time.monotonic() - t_start
    bad = {k: v for k, v in result.statuses.items() if v not in (0, -2)}
    if bad:
        name, code = next(iter(bad.items()))
        raise GraphError(_failure(name, code, log_dir))
    return result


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


__all__ = ["GraphError", "GraphResult", "run_graph", "start_names"]
