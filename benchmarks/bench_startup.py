"""CPU time of starting things: each node process's imports and blocks, the CLI, one graph.

Run:  .venv/bin/python benchmarks/bench_startup.py [--repeat 3] [--no-graph]

1. every node executable: a fresh interpreter imports the node's module and builds and
   runs its blocks as the node does (the default configuration; what
   test/test_node_imports.py checks), without rclpy.init; printed with the heavy
   modules it loaded (scipy subpackages, rosbags, matplotlib);
2. ``piezo-openloop run`` refused at once by a bad value (no node starts): the CLI's own
   start-up;
3. one lockstep run of the default seven-process graph, 100 samples (start-up, discovery
   and shutdown dominate): the user + system CPU of all node processes.

Each figure is the median of ``--repeat`` runs, user + system CPU (s) of the child
processes (resource.getrusage(RUSAGE_CHILDREN)); the machine's load is printed with them.
To measure another tree (another commit): run this script from that tree's folder with
PYTHONPATH set to it (the child interpreters import the package from the working
directory first), e.g.  git archive COMMIT | tar -x -C /tmp/t && cd /tmp/t &&
PYTHONPATH=$PWD .../python .../benchmarks/bench_startup.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as in the nodes and the tests

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HEAVY = ("scipy.signal", "scipy.stats", "scipy.optimize", "scipy.linalg", "rosbags", "matplotlib")

PROBE = r"""
import importlib, json, sys
import numpy as np
from piezo_openloop.graph import chain
from piezo_openloop.graph.runconfig import resolve_run

name, module = sys.argv[1], sys.argv[2]
importlib.import_module(module)
graph = "closed_loop" if name == "pi_controller" else None
params = resolve_run("default", "staircase", graph=graph)[name]
channels = range(len(params["channels"]))
if name in chain.BUILDERS:
    blocks = [chain.BUILDERS[name](params, i) for i in channels]
elif name == "plant_simulator":
    blocks = [chain.build_plant(params, i) for i in channels]
elif name == "actuator_driver":
    blocks = [chain.build_driver(params)]
else:
    blocks = []
for block in blocks:
    block.process(np.zeros(2))
    block.reset()
    for v in 3e-5 + 2e-5 * np.sin(np.linspace(0.0, 6.0, 100)):
        block.step(float(v))
print(json.dumps(sorted(sys.modules)))
"""

GRAPH = r"""
import sys
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.graph.rosenv import apply_to_environ, reserve_domain_id
from piezo_openloop.graph.runconfig import resolve_run

lease = reserve_domain_id()
apply_to_environ(lease)
gen = {"pacing": "lockstep", "scenario": {"dwell_s": 0.05, "duration_s": 0.1}}
run = resolve_run("default", "staircase", {"reference_generator": gen})
try:
    run_graph(run, sys.argv[1], scenario_name="staircase", storage="sqlite3")
finally:
    lease.release()
"""


def child_cpu(args: list[str]) -> tuple[float, str]:
    """User + system CPU (s) of running ``args`` to the end (and its children), stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(args, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, out


def median_cpu(args: list[str], repeat: int) -> tuple[float, str]:
    runs = [child_cpu(args) for _ in range(repeat)]
    return statistics.median(cpu for cpu, _ in runs), runs[-1][1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-graph", action="store_true", help="skip the graph run (3.)")
    a = ap.parse_args()
    from piezo_openloop.registry import executables

    print(f"load {os.getloadavg()[0]:.1f}; CPU s (median of {a.repeat})")
    total = 0.0
    for name, entry in sorted(executables().items()):
        module = entry.split(":")[0]
        cpu, out = median_cpu([sys.executable, "-c", PROBE, name, module], a.repeat)
        total += cpu
        loaded = set(json.loads(out)) if out.strip() else set()
        heavy = ", ".join(m for m in HEAVY if m in loaded) or "-"
        print(f"  node {name:20s} {cpu:5.2f}  loads: {heavy}")
    print(f"  nodes, sum                {total:5.2f}")
    refused = ["run", "--set", "actuator_driver:limits.v_max=5000"]
    cpu, _ = median_cpu([sys.executable, "-m", "piezo_openloop.cli.main", *refused], a.repeat)
    print(f"  cli run (refused)         {cpu:5.2f}")
    if not a.no_graph:
        runs = []
        for _ in range(a.repeat):
            bag = Path(tempfile.mkdtemp()) / "bag"
            runs.append(child_cpu([sys.executable, "-c", GRAPH, str(bag)])[0])
        print(f"  graph run, 100 samples    {statistics.median(runs):5.2f}")
    print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
