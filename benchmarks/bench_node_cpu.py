"""CPU per message of each node process in a lockstep run (Linux /proc), by difference.

Run:  .venv/bin/python benchmarks/bench_node_cpu.py [--blocks 100] [--executor events,single]

For each executor (``PIEZO_OPENLOOP_EXECUTOR``), two lockstep runs of the seven-process
graph (bench_graph.py's model and scenario) with ``--short`` and ``--long`` samples at
B samples per message; each node process's user + system CPU time is read from /proc
until it exits, and the difference between the two runs over the difference in
messages is its CPU per message (start-up, imports and discovery cancel out).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as in the nodes, before numpy

import argparse
import tempfile
import threading
import time
from pathlib import Path

from bench_graph import graph_run  # benchmarks/ is the script's folder

TICK = os.sysconf("SC_CLK_TCK")


def node_cpu(b: int, n: int) -> dict[str, float]:
    """CPU seconds of each node process of one lockstep run of n samples."""
    tmp = tempfile.mkdtemp()
    last: dict[str, float] = {}
    done = threading.Event()

    def poll() -> None:
        while not done.is_set():
            for pid in (p for p in os.listdir("/proc") if p.isdigit()):
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        args = f.read().split(b"\0")
                    if b"piezo_openloop.nodes" not in args or b"--params-file" not in args:
                        continue
                    if not args[args.index(b"--params-file") + 1].decode().startswith(tmp):
                        continue
                    name = args[args.index(b"piezo_openloop.nodes") + 1].decode()
                    with open(f"/proc/{pid}/stat") as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                    last[name] = (int(fields[11]) + int(fields[12])) / TICK
                except (OSError, ValueError, IndexError):
                    pass
            time.sleep(0.2)

    th = threading.Thread(target=poll, daemon=True)
    th.start()
    graph_run(Path(tmp), "cpu", 1000.0, n, "lockstep", b=b)
    done.set()
    th.join()
    return last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100, help="samples_per_message B")
    ap.add_argument("--short", type=int, default=50_000, help="samples of the short run")
    ap.add_argument("--long", type=int, default=350_000, help="samples of the long run")
    ap.add_argument("--executor", default="events,single")
    args = ap.parse_args()
    b = args.blocks
    messages = -(-args.long // b) - -(-args.short // b)
    for executor in args.executor.split(","):
        os.environ["PIEZO_OPENLOOP_EXECUTOR"] = executor
        short, long_ = node_cpu(b, args.short), node_cpu(b, args.long)
        print(f"executor {executor}, B={b}, load {os.getloadavg()[0]:.1f} (2 cores):")
        per = {k: (long_[k] - short.get(k, 0.0)) / messages * 1e6 for k in long_}
        for name, us in sorted(per.items(), key=lambda kv: -kv[1]):
            print(f"  {name:<20} {us:7.0f} us CPU per message")
        total = sum(per.values())
        print(
            f"  {'all seven':<20} {total:7.0f} us CPU per message: at most "
            f"{2 * b / (total * 1e-6):.0f} samples/s on two free cores"
        )


if __name__ == "__main__":
    main()
