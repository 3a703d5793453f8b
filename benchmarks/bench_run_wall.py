"""Wall time of ``piezo-openloop run`` with its defaults (the 2 s default scenario).

Run:  .venv-jazzy/bin/python benchmarks/bench_run_wall.py [--rounds 3] [--against TREE]

Each round runs the command as a user would (a fresh interpreter, the default
configuration and scenario, a new bag) and prints the load average at its start, its
wall time, the launcher's graph time (start of the first node to the exit of the last,
the ``s wall`` it prints) and the user + system CPU of the command and its node
processes.  ``--against TREE`` runs, before each round's run of this tree, the same
command from another source tree (e.g. ``git archive main | tar -x -C /tmp/main``)
with the same interpreter, PYTHONPATH set to it: the two back to back, so the ratio
holds on a shared machine where the absolute figures follow the load.  Issue 26's
target: <= 10 s of wall time at load 10.

Measured (branch perf, 2026-12-24, 2 cores shared with six developers; ``--rounds 2
--against /tmp/perfwork/main_tree``, main at 8f4ab68 from ``git archive``), at load
19-22, the machine's load then, not 10 (target not shown):

    round 1: main total 18.5 s, graph 13.6 s, CPU 10.9 s; perf 16.3 s, 12.9 s, 8.8 s
    round 2: main total 18.1 s, graph 13.3 s, CPU 10.2 s; perf 18.8 s, 13.8 s, 9.6 s

The CPU cut: rosbags' type store is no longer loaded by every node with B > 1 (about
0.4 s of CPU each, six nodes; nodes/blocks.py checks block layouts with rclpy).  Not
cut (measured in the node logs of one run at load 19-22): the recorder is constructed
last (about 1 s of CPU: rosbags' type store for the bag), then discovery and the 0.5 s
settle before the first sample; the generator's flush before exit waits 0.9-1.3 s for
the recorder's acknowledgement at Fast DDS's 3 s heartbeat (a 0.1 s heartbeat profile
removed that wait but cost 11-33 % more CPU per real-time second, so it was dropped);
the CLI before the start and after the stop (0.6 s and 0.4 s of CPU, 3 s and 2 s of
wall time at that load).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_run(tree: Path) -> tuple[float, float, float]:
    """(wall s, graph s, CPU s) of ``run`` from source tree ``tree``."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if tree != HERE:
        env["PYTHONPATH"] = str(tree)
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "piezo_openloop.cli.main", "run", "--bag", f"{d}/bag"]
        cpu0, t0 = children_cpu(), time.monotonic()
        out = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
        wall, cpu = time.monotonic() - t0, children_cpu() - cpu0
    if out.returncode != 0:
        raise SystemExit(f"{tree}: run failed ({out.returncode}): {out.stderr.strip()[-500:]}")
    graph = re.search(r"\(([\d.]+) s wall", out.stdout)
    return wall, float(graph.group(1)) if graph else float("nan"), cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--against", type=Path, help="another source tree, run first each round")
    a = ap.parse_args()
    trees = ([("other", a.against.resolve())] if a.against else []) + [("this", HERE)]
    for r in range(a.rounds):
        for label, tree in trees:
            load = os.getloadavg()[0]
            wall, graph, cpu = one_run(tree)
            print(
                f"round {r + 1} {label} (load {load:.1f}): total {wall:.1f} s, graph "
                f"{graph:.1f} s, CPU {cpu:.1f} s",
                flush=True,
            )


if __name__ == "__main__":
    main()
