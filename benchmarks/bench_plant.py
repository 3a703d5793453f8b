"""Plant simulator speed: simulated seconds per wall-clock second.

For every preset in config/plants, at 1 kHz and 10 kHz, streaming (``Plant.step`` per
sample, what the plant_simulator node does) and batch (``Plant.process``).  The input is
a 5 Hz sine plus steps (hysteresis reversals, creep and ringing all active).  Also times
the bimorph paper's 1200 s creep hold at 1 kHz in batch (target < 30 s, i.e. >= 40x).

    .venv/bin/python benchmarks/bench_plant.py [--quick]
"""

from __future__ import annotations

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    scale = 0.2 if args.quick else 1.0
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
