"""Node-graph throughput, loss and latency over real DDS (loopback), on this machine.

Run:  .venv/bin/python benchmarks/bench_graph.py [--quick]

1. lockstep throughput (samples/s) of the seven-process graph and of the single-process
   graph (``run --single-process``): N samples, window 50; the rate is N over the span of
   the recorder's receive times of the displacement samples (start-up excluded);
2. the highest realtime sample rate of those tried that runs ``--duration`` s (default 60)
   with zero loss on every topic;
3. end-to-end latency at 250 Hz realtime: recorder receive time of the displacement sample
   minus that of the reference sample with the same stamp (both taken by the recorder, one
   clock): median / p99 / max.

All stages run (ZVD shaper, linear creep compensator, 7-operator PI inverse) on the
bimorph preset.  The figures depend on the machine's load: report them with it.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from common import receive_times  # benchmarks/ is the script's folder

from piezo_openloop.core.creep import KelvinVoigtCreep, LinearCreepCompensator
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.graph.launcher import GraphError, run_graph
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.io import SIGNALS
from piezo_openloop.params.files import dump_params
from piezo_openloop.registry import STAGES

TOPICS = SIGNALS


def write_model(path: Path, fs: float) -> Path:
    pi = PrandtlIshlinskii(
        np.linspace(0, 75, 7), [1.0e-6, 0.2e-6, 0.1e-6, 0.05e-6, 0.03e-6, 0.02e-6, 0.01e-6]
    )
    creep = KelvinVoigtCreep(1.0, [0.02, 0.015, 0.01], [1.0, 15.0, 150.0], 1.0 / fs)
    wn = 2 * math.pi * min(100.0, fs / 8)
    dump_params(
        {
            "hysteresis": HysteresisCompensator(pi).to_params(),
            "creep": LinearCreepCompensator.from_model(creep).to_params(),
            "shaper": {"type": "zvd", "wn": wn, "zeta": 0.05},
        },
        path,
    )
    return path


def graph_run(
    tmp: Path, name: str, fs: float, n: int, pacing: str, single: bool = False, b: int = 1
) -> Path:
    """A 60 um 1 Hz sine of ``n`` samples at ``fs`` through the graph, ``b`` samples per
    message (lockstep window 50 samples, or 10 messages for b > 1); returns the bag."""
    model = write_model(tmp / f"{name}_model.yaml", fs)
    overrides = {s: {"model_file": str(model)} for s in STAGES}
    overrides["*"] = {"sample_rate_hz": fs, "samples_per_message": b}
    overrides["reference_generator"] = {
        "pacing": pacing,
        "window": 50 if b == 1 else 10 * b,
        "scenario": {
            "type": "sine",
            "amplitude_m": 60e-6,
            "frequency_hz": 1.0,
            "start_time_s": 0.0,
            "duration_s": n / fs,
        },
    }
    run = resolve_run("default", None, overrides)
    bag = tmp / name
    run_graph(run, bag, scenario_name=name, single_process=single)
    return bag


def lockstep_rate(tmp: Path, n: int, single: bool) -> float:
    bag = graph_run(tmp, f"lockstep_{'one' if single else 'seven'}", 1000.0, n, "lockstep", single)
    disp = np.array(sorted(receive_times(bag)["displacement"].values()), dtype=np.int64)[:n]
    return (n - 1) / ((disp[-1] - disp[0]) * 1e-9)


def lost(bag: Path, n: int) -> dict[str, int]:
    times = receive_times(bag)
    return {t: n - min(len(times.get(t, {})), n) for t in TOPICS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (10 s, 5000 samples)")
    ap.add_argument("--duration", type=float, default=60.0, help="realtime run length (s)")
    ap.add_argument("--rates", default="250,500,750,1000", help="realtime rates to try (Hz)")
    args = ap.parse_args()
    n_lock = 5000 if args.quick else 20000
    duration = 10.0 if args.quick else args.duration
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for single in (False, True):
            rate = lockstep_rate(tmp, n_lock, single)
            label = "single-process" if single else "seven processes"
            print(f"lockstep, {label:16s}: {rate:7.0f} samples/s ({n_lock} samples, window 50)")
        best = None
        for fs in (float(r) for r in args.rates.split(",")):
            n = round(fs * duration)
            try:
                bag = graph_run(tmp, f"realtime_{fs:g}", fs, n, "realtime", False)
                missing = lost(bag, n)
            except GraphError as exc:
                print(f"realtime {fs:6g} Hz x {duration:g} s: failed ({exc})")
                break
            total = sum(missing.values())
            print(
                f"realtime {fs:6g} Hz x {duration:g} s: {total} samples lost",
                missing if total else "",
            )
            if total:
                break
            best = fs
        print(f"highest zero-loss realtime rate tried: {best} Hz")
        bag = graph_run(tmp, "latency_250", 250.0, int(250 * duration), "realtime", False)
        times = receive_times(bag)
        ref, disp = times["reference"], times["displacement"]
        lat = np.array([disp[s] - ref[s] for s in ref if s in disp], dtype=float) * 1e-6
        print(
            f"latency reference -> displacement at 250 Hz: median {np.median(lat):.2f} ms, "
            f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms ({lat.size} samples)"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
