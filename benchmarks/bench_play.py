"""The play operators' batch ways (piezo_openloop/core/hysteresis/play.py) on one core.

Run:  .venv-jazzy/bin/python benchmarks/bench_play.py [--repeats 7]

For records of the shapes the identification and the diagnosis meet (a staircase, a
triangle, a sweep, a noisy triangle that reverses every few samples) and 10 and 40
thresholds: the CPU time of ``play_operator_matrix`` in the way it chooses and in the
clamp scan alone (the way of the previous release), median, min and max of the repeats,
and their ratio.  Both give the same values bit for bit (checked here too).  The figures
depend on the machine's load: it is printed with them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import numpy as np

from piezo_openloop.core.hysteresis import play


def records(rng: np.random.Generator) -> dict[str, np.ndarray]:
    t = np.arange(20000) * 1e-3  # 20 s at 1 kHz, in V
    tri = 50.0 * (1.0 - np.abs((t * 0.25) % 1.0 * 2.0 - 1.0))
    return {
        "staircase": np.repeat(rng.uniform(0.0, 100.0, 40), 500),
        "triangle": tri,
        "sweep": 50.0 * np.sin(2 * np.pi * (0.1 + 0.5 * t) * t),
        "noisy triangle": tri + rng.normal(0.0, 0.05, t.size),
    }


def cpu_times(args: tuple, repeats: int) -> np.ndarray:
    """CPU seconds of play_operator_matrix(*args), ``repeats`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.process_time()
        play.play_operator_matrix(*args)
        out.append(time.process_time() - t0)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; CPU ms per call, median [min, max]")
    rng = np.random.default_rng(0)
    for name, x in records(rng).items():
        for m in (10, 40):
            r = np.linspace(0.0, 40.0, m)
            z = np.zeros(m)
            way = "runs" if play._monotone_runs(x) is not None else "scan"
            chosen = play.play_operator_matrix(x, r, z)
            t_chosen = cpu_times((x, r, z), args.repeats)
            saved = play._MIN_RUN
            play._MIN_RUN = x.size  # the clamp scan only
            try:
                assert np.array_equal(chosen, play.play_operator_matrix(x, r, z))
                t_scan = cpu_times((x, r, z), args.repeats)
            finally:
                play._MIN_RUN = saved
            a, b = np.median(t_chosen) * 1e3, np.median(t_scan) * 1e3
            print(
                f"{name:15s} m={m:2d} {way}: {a:7.2f} [{t_chosen.min() * 1e3:.2f}, "
                f"{t_chosen.max() * 1e3:.2f}]  scan: {b:7.2f} [{t_scan.min() * 1e3:.2f}, "
                f"{t_scan.max() * 1e3:.2f}]  ratio {b / a:5.1f}x"
            )


if __name__ == "__main__":
    main()
