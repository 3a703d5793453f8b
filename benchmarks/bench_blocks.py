"""Blocks of samples per message (``samples_per_message`` B) over real DDS, on this machine.

Run:  .venv/bin/python benchmarks/bench_blocks.py [--quick] [--blocks 1,100] [--repeats 3]
          [--executor events,single]

In one run, for each B (default 1 and 100), with all stages on (ZVD shaper, linear creep
compensator, 7-operator PI inverse, bimorph preset):

1. lockstep throughput of the seven-process graph: N samples over the span of the
   recorder's receive times of the displacement messages (start-up excluded); window
   50 samples for B = 1 (as bench_graph.py), 10 B for B > 1; ``--repeats`` runs per B
   (median, min, max) and the ratio of the medians to B = 1;
2. realtime at ``--rate`` (default 10 kHz) for ``--duration`` s (default 60): samples
   lost on every topic (B = 1 only with ``--realtime-b1``: it is known to lose samples
   above 2 kHz, and the failing run takes minutes);
3. latency of that realtime run: recorder receive time of the displacement message
   minus that of the reference message holding the same samples (transport through the
   five hops), and the worst sample's added latency (B - 1) / fs + transport;
4. offline, one core: the compensator chain's process() per block of B (us/sample; the
   7-operator PI model of the graph runs and the default bimorph model,
   config/models/bimorph.yaml) and the plant's process() per block of B at 10 kHz
   (times real time), CPU time, medians of 3.

The figures depend on the machine's load: they are printed with it.
"""

from __future__ import annotations

import os

# one BLAS thread, as in the nodes (piezo_openloop/nodes/__init__.py): before numpy
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_graph import graph_run, write_model  # benchmarks/ is the script's folder
from common import receive_times

from piezo_openloop.core.block import Series
from piezo_openloop.graph.chain import BUILDERS, build_plant
from piezo_openloop.graph.launcher import GraphError
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.io import SIGNALS
from piezo_openloop.nodes.common import EXECUTOR_ENV
from piezo_openloop.params.resources import config_dir
from piezo_openloop.registry import STAGES


def lockstep_rate(tmp: Path, n: int, b: int) -> float:
    bag = graph_run(tmp, f"lockstep_b{b}", 1000.0, n, "lockstep", b=b)
    disp = receive_times(bag)["displacement"]
    t = np.array(sorted(disp.values()), dtype=np.int64)
    first_block = t[t > t[0]][0] if b > 1 else t[0]  # the span of n - b samples
    return (n - b) / ((t[-1] - first_block) * 1e-9) if b > 1 else (n - 1) / ((t[-1] - t[0]) * 1e-9)


def realtime(tmp: Path, fs: float, duration: float, b: int) -> None:
    n = round(fs * duration)
    try:
        bag = graph_run(tmp, f"realtime_b{b}", fs, n, "realtime", b=b)
    except GraphError as exc:
        print(f"  realtime {fs:g} Hz x {duration:g} s, B={b}: failed ({exc})")
        return
    times = receive_times(bag)
    # temperature: one message per block (its first sample)
    want = {t: -(-n // b) if t == "temperature" else n for t in SIGNALS}
    lost = {t: want[t] - min(len(times.get(t, {})), want[t]) for t in SIGNALS}
    total = sum(lost.values())
    print(f"  realtime {fs:g} Hz x {duration:g} s, B={b}: {total} lost", lost if total else "")
    ref, disp = times["reference"], times["displacement"]
    firsts = sorted(ref)[::b]  # one sample per message
    lat = np.array([disp[s] - ref[s] for s in firsts if s in disp], dtype=float) * 1e-6
    batching = (b - 1) / fs * 1e3
    # the first seconds include late DDS matches between the nodes (TRANSIENT_LOCAL
    # delivers the samples, late): the steady state is after them
    steady = lat[int(2.0 * fs / b) :]
    for label, x in (("whole run", lat), ("after the first 2 s", steady)):
        if x.size:
            print(
                f"  latency B={b}, {label}: transport reference -> displacement median "
                f"{np.median(x):.2f} ms, p99 {np.percentile(x, 99):.2f} ms, max {x.max():.2f} "
                f"ms ({x.size} messages); worst sample (B-1)/fs + transport: "
                f"{batching + np.median(x):.2f} ms median, {batching + x.max():.2f} ms max"
            )


def block_cpu_times(block, u: np.ndarray, b: int, repeats: int) -> list[float]:
    """CPU seconds of one pass of ``block`` over ``u`` in blocks of ``b`` samples
    (``step`` per sample for b = 1), from reset, ``repeats`` times."""
    times = []
    for _ in range(repeats):
        block.reset()
        t0 = time.process_time()
        for k in range(0, u.size, b):
            block.process(u[k : k + b]) if b > 1 else block.step(float(u[k]))
        times.append(time.process_time() - t0)
    return times


def offline(fs: float, b: int, tmp: Path, repeats: int = 3) -> None:
    """Chain (7-operator PI model of the graph runs, and the default bimorph model) and
    plant per block of B, one core: medians over ``repeats`` runs (CPU time)."""
    run = resolve_run("default", None, {"*": {"sample_rate_hz": fs}})
    n = 100_000 if b > 1 else 20_000
    t = np.arange(n) / fs
    y = 60e-6 * (0.5 + 0.5 * np.sin(2 * math.pi * 5.0 * t))
    models = {
        "7-operator PI": write_model(tmp / f"offline_{b}.yaml", fs),
        "bimorph model": config_dir() / "models" / "bimorph.yaml",
    }
    figures = []
    for label, model in models.items():
        params = {s: {**run[s], "model_file": str(model)} for s in STAGES}
        chain = Series([BUILDERS[s](params[s]) for s in STAGES])
        cost = [c / n * 1e6 for c in block_cpu_times(chain, y[:n], b, repeats)]
        figures.append(f"chain ({label}) {np.median(cost):.2f} us/sample")
    plant = build_plant(run["plant_simulator"])
    u = 30.0 + 22.5 * np.sin(2 * math.pi * 5.0 * t) + 15.0 * (np.floor(t / 0.5) % 2)
    plant.process(u[:2])  # as the node: the block path's matrices built before timing
    factors = [(n / fs) / c for c in block_cpu_times(plant, u[:n], b, repeats)]
    figures.append(f"plant {np.median(factors):.1f}x real time")
    print(f"  offline B={b} at {fs:g} Hz (CPU time, median of {repeats}): " + ", ".join(figures))


def run_all(args: argparse.Namespace, duration: float, with_offline: bool) -> None:
    """Every B of ``args.blocks``: offline (``with_offline``), lockstep, realtime, with
    the executor set in the environment."""
    lockstep: dict[int, list[float]] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for b in (int(x) for x in args.blocks.split(",")):
            print(f"samples_per_message B={b}:")
            if with_offline:
                offline(args.rate, b, tmp)
            n = (5000 if args.quick else 20000) if b == 1 else (50_000 if args.quick else 300_000)
            if not args.skip_lockstep:
                rates = []
                for r in range(args.repeats):
                    (tmp / f"r{r}").mkdir(exist_ok=True)
                    rates.append(lockstep_rate(tmp / f"r{r}", n, b))
                    print(
                        f"  lockstep, seven processes: {rates[-1]:8.0f} samples/s ({n} "
                        f"samples, load {os.getloadavg()[0]:.1f})"
                    )
                lockstep[b] = rates
                if len(rates) > 1:
                    print(
                        f"  lockstep B={b}: median {np.median(rates):.0f}, "
                        f"min {min(rates):.0f}, max {max(rates):.0f} samples/s"
                    )
            print(f"  load average now: {os.getloadavg()[0]:.2f}")
            if not args.skip_realtime and (b > 1 or args.realtime_b1):
                realtime(tmp, args.rate, duration, b)
    if 1 in lockstep and len(lockstep) > 1:
        base = float(np.median(lockstep[1]))
        for b, rates in lockstep.items():
            if b != 1:
                target = " (target 30 000 at B = 100)" if b == 100 else ""
                print(
                    f"lockstep B={b} / B=1: {np.median(rates) / base:.0f}x "
                    f"({np.median(rates):.0f} / {base:.0f} samples/s, medians){target}"
                )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (10 s, fewer samples)")
    ap.add_argument("--blocks", default="1,100", help="samples_per_message values")
    ap.add_argument("--rate", type=float, default=10000.0, help="realtime rate (Hz)")
    ap.add_argument("--duration", type=float, default=60.0, help="realtime run length (s)")
    ap.add_argument("--realtime-b1", action="store_true", help="also run realtime at B=1")
    ap.add_argument("--skip-realtime", action="store_true")
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument("--repeats", type=int, default=3, help="lockstep runs per B")
    ap.add_argument(
        "--executor",
        default="events",
        help="node executors to run, comma separated: events (the default, "
        "rclpy.experimental.EventsExecutor) and/or single (rclpy's standard "
        "SingleThreadedExecutor); sets PIEZO_OPENLOOP_EXECUTOR",
    )
    args = ap.parse_args()
    duration = 10.0 if args.quick else args.duration
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    for i, executor in enumerate(args.executor.split(",")):
        os.environ[EXECUTOR_ENV] = executor
        print(f"executor: {executor} ({EXECUTOR_ENV})")
        run_all(args, duration, with_offline=i == 0)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
