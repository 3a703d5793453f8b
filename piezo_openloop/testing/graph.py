"""Node graphs started by a test (the ``piezo_graph`` fixture): real node processes in
the session's domain, the same start, wait and stop as ``piezo-openloop run``
(:class:`piezo_openloop.graph.launcher.GraphProcesses`).  No ROS import."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from piezo_openloop.graph.launcher import GraphProcesses, GraphResult, prepare_graph
from piezo_openloop.graph.runconfig import RunParams, resolve_run
from piezo_openloop.signals import SIGNALS


class GraphRun:
    """One run's node processes.  ``run`` is the resolved configuration as given (the
    offline chain's input), ``bag`` and ``log_dir`` where the run writes."""

    def __init__(self, run: RunParams, processes: GraphProcesses) -> None:
        self.run = run
        self.processes = processes
        self.bag: Path = processes.prepared.bag
        self.log_dir: Path = processes.prepared.log_dir

    @property
    def result(self) -> GraphResult:
        """Bag, logs, exit status of each stopped node, wall time (s)."""
        return self.processes.result

    def start_node(self, name: str) -> None:
        """Start a node of the run that :meth:`PiezoGraphs.start` left out."""
        self.processes.start_node(name)

    def wait(self) -> GraphRun:
        """Until the reference generator has finished the run, then stop every node (the
        recorder last: the bag is finalized).  GraphError when the run fails, a node
        exits early or with an error, or the run outlasts its timeout."""
        try:
            self.processes.wait()
        finally:
            self.stop()
        self.processes.check_statuses()
        return self

    def stop(self) -> dict[str, int]:
        """Stop every node still running (SIGINT, SIGTERM, SIGKILL; stop order); the
        exit status of each.  Idempotent."""
        return self.processes.stop()

    def pid(self, name: str) -> int:
        """The process id of node ``name`` (its process group id too)."""
        return self.processes.procs[name].pid

    def send_signal(self, sig: int = signal.SIGINT, names: Iterable[str] | None = None) -> None:
        """``sig`` to the process group of each named node (default: every node at once,
        as ``ros2 launch`` does on Ctrl-C)."""
        for name in self.processes.procs if names is None else names:
            if self.processes.procs[name].poll() is None:
                os.killpg(self.pid(name), sig)

    def log(self, name: str) -> str:
        """What node ``name`` printed so far ('' before it printed)."""
        path = self.log_dir / f"{name}.log"
        return path.read_text(errors="replace") if path.is_file() else ""

    def data(self, run_only: bool = True, channel: str | None = None) -> Any:
        """The bag as :class:`piezo_openloop.io.RunData` (after :meth:`wait` or
        :meth:`stop`) of ``channel`` (default the first); ``run_only``: the samples
        where the reference exists (without the driver's end-of-run ramp)."""
        from piezo_openloop.io import load_run

        data = load_run(self.bag, channel)
        return data.drop_missing(("reference",)) if run_only else data

    def offline(self, t0_ns: int | None = None) -> Any:
        """The offline chain (``simulate``'s blocks) on the same configuration, with the
        bag's first stamp (``t0_ns`` ns) unless given: a RunData."""
        from piezo_openloop.graph.simulate import simulate_run

        if t0_ns is None:
            t0_ns = self.data().t0_ns
        return simulate_run(self.run, t0_ns=t0_ns)

    def assert_matches_offline(
        self, signals: Sequence[str] | None = None, rtol: float = 1e-12, atol: float = 1e-18
    ) -> None:
        """The bag equals the offline chain sample for sample: the same stamps, each of
        ``signals`` (default every signal the offline run has) within rtol/atol (SI)."""
        import numpy as np

        graph = self.data()
        offline = self.offline(graph.t0_ns)
        np.testing.assert_array_equal(graph.time, offline.time)
        for name in SIGNALS if signals is None else signals:
            want = getattr(offline, name)
            if want is None and signals is None:
                continue
            got = getattr(graph, name)
            assert got is not None, f"{name} is missing from the bag"
            np.testing.assert_allclose(got, want, rtol=rtol, atol=atol, err_msg=name)


class PiezoGraphs:
    """What the ``piezo_graph`` fixture yields: start runs, each in a folder of its own
    under ``root``; :meth:`stop_all` (the fixture's teardown) stops them all."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.runs: list[GraphRun] = []

    def start(
        self,
        config: str | Path = "default",
        scenario: str | Path | None = None,
        overrides: Mapping[str, Mapping[str, Any]] | None = None,
        *,
        run: RunParams | None = None,
        nodes: Sequence[str] | None = None,
        without: Sequence[str] = (),
        scenario_name: str = "",
        storage: str = "mcap",
        single_process: bool = False,
        timeout_s: float | None = None,
    ) -> GraphRun:
        """Start the graph of ``config`` + ``scenario`` + ``overrides``
        (:func:`piezo_openloop.graph.runconfig.resolve_run`; names in config/ or paths),
        or of the resolved ``run``; only ``nodes`` (default every node of the run),
        less ``without``, each with the whole run's params file.  The generator, when
        started, waits for every node of its graph (a node of the user's in the test
        process that publishes ``displacement`` stands for ``plant_simulator``)."""
        if run is None:
            run = resolve_run(config, scenario, overrides)
        folder = self.root / f"run{len(self.runs)}"
        prepared = prepare_graph(
            run, folder / "bag", scenario_name, storage, None, timeout_s, single_process
        )
        unknown = sorted((set(nodes or ()) | set(without)) - set(run))
        if unknown:
            raise ValueError(f"nodes {unknown} are not in the run: {sorted(run)}")
        order = GraphProcesses(prepared).names  # the registry's start order
        names = [n for n in order if (nodes is None or n in nodes) and n not in without]
        processes = GraphProcesses(prepared, single_process, names)
        graph = GraphRun(run, processes)
        self.runs.append(graph)
        processes.start()
        return graph

    def run(self, *args: Any, **kwargs: Any) -> GraphRun:
        """:meth:`start` and :meth:`GraphRun.wait`: a finished run."""
        return self.start(*args, **kwargs).wait()

    def stop_all(self) -> None:
        """Stop every process of every run (also when one stop is interrupted)."""
        pending: BaseException | None = None
        for graph in self.runs:
            try:
                graph.stop()
            except BaseException as exc:  # the other runs are stopped first
                pending = pending or exc
        if pending is not None:
            raise pending
