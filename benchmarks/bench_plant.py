"""Plant simulator speed: simulated seconds per wall-clock second.

1. Block mode (what the plant_simulator node runs with ``samples_per_message`` B): every
   preset at 10 kHz, ``Plant.process`` on blocks of B = 10 and 100 samples (B = 1:
   ``Plant.step``), times real time in CPU time and in wall time, median and min..max
   over repeats, against the issue #16 target (>= 100x real time at 10 kHz, B = 100),
   with the load average.
2. For every preset, at 1 kHz and 10 kHz, streaming (``Plant.step`` per sample) and
   batch (``Plant.process`` on the whole record).  The input is a 5 Hz sine plus steps
   (hysteresis reversals, creep and ringing all active).  Also times the bimorph paper's
   1200 s creep hold at 1 kHz in batch (target < 30 s, i.e. >= 40x).

    .venv/bin/python benchmarks/bench_plant.py [--quick]
"""

from __future__ import annotations

import os

# one BLAS thread, as in the nodes (piezo_openloop/nodes/__init__.py): before numpy
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import numpy as np

from piezo_openloop.plant import load_plant, preset_names


def command(duration_s: float, fs: float) -> np.ndarray:
    """Actuator voltage command (V): 5 Hz sine on 30 V plus 15 V steps every 0.5 s."""
    t = np.arange(round(duration_s * fs)) / fs
    return 30.0 + 22.5 * np.sin(2 * np.pi * 5.0 * t) + 15.0 * (np.floor(t / 0.5) % 2)


def real_time_factor(name: str, fs: float, mode: str, duration_s: float) -> float:
    plant = load_plant(name, seed=0, sample_rate_hz=fs)
    u = command(duration_s, fs)
    if mode == "step":
        step = plant.step
        values = u.tolist()
        t0 = time.perf_counter()
        for x in values:
            step(x)
        wall = time.perf_counter() - t0
    else:
        t0 = time.perf_counter()
        plant.process(u)
        wall = time.perf_counter() - t0
    return duration_s / wall


TARGET_X = 100.0  # issue #16: plant in block mode at 10 kHz


def block_mode(duration_s: float, repeats: int, fs: float = 10000.0) -> None:
    """Times real time of process() per block of B (B = 1: step), CPU and wall."""
    u = command(duration_s, fs)
    print(
        f"block mode at {fs:g} Hz, {duration_s:g} s per run, {repeats} repeats, "
        f"load {os.getloadavg()[0]:.1f} (2 cores)"
    )
    print(f"  {'preset':<12} {'B':>4} {'cpu x median':>13} {'min..max':>15} {'wall x median':>14}")
    for name in preset_names():
        for b in (1, 10, 100):
            cpu, wall = [], []
            for _ in range(repeats if b > 1 else 1):
                plant = load_plant(name, seed=0, sample_rate_hz=fs)
                plant.process(u[:2])  # builds what the block path needs, as the node does
                plant.reset()
                values = u.tolist()
                c0, w0 = time.process_time(), time.perf_counter()
                if b == 1:
                    step = plant.step
                    for x in values[: u.size // 5]:
                        step(x)
                    scale = 5.0
                else:
                    for k in range(0, u.size, b):
                        plant.process(u[k : k + b])
                    scale = 1.0
                cpu.append(duration_s / scale / (time.process_time() - c0))
                wall.append(duration_s / scale / (time.perf_counter() - w0))
            med = float(np.median(cpu))
            verdict = ""
            if b == 100:
                verdict = "meets" if med >= TARGET_X else "MISSES"
                verdict += f" the {TARGET_X:g}x target (CPU time)"
            print(
                f"  {name:<12} {b:>4} {med:>11.1f}x {min(cpu):>6.1f}..{max(cpu):<6.1f} "
                f"{np.median(wall):>12.1f}x  {verdict}"
            )
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    scale = 0.2 if args.quick else 1.0
    block_mode(2.0 if args.quick else 5.0, 3 if args.quick else 7)
    print(f"{'preset':<12} {'rate':>7} {'step x':>9} {'batch x':>9}   (simulated s / wall s)")
    for name in preset_names():
        for fs in (1000.0, 10000.0):
            dur_step = scale * (5.0 if fs == 1000.0 else 1.0)
            dur_batch = scale * (60.0 if fs == 1000.0 else 10.0)
            s = real_time_factor(name, fs, "step", dur_step)
            b = real_time_factor(name, fs, "process", dur_batch)
            print(f"{name:<12} {fs:>7.0f} {s:>9.1f} {b:>9.1f}")
    hold_s = 1200.0 * scale
    plant = load_plant("bimorph", seed=0, sample_rate_hz=1000.0)
    t0 = time.perf_counter()
    plant.simulate(np.full(round(hold_s * 1000), 30.0))
    wall = time.perf_counter() - t0
    print(f"bimorph {hold_s:.0f} s creep hold at 1 kHz (batch): {wall:.2f} s wall")


if __name__ == "__main__":
    main()
