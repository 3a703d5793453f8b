"""The Bouc-Wen model and its inverse (piezo_openloop/core/hysteresis/bouc_wen.py), one core.

Run:  .venv-jazzy/bin/python benchmarks/bench_bouc_wen.py [--repeats 5]

1. Per sample: 100 000 samples of a triangle (0..60 um, 1 s period at 1 kHz) with
   0.1 um of noise through the inverse of the shipped default model
   (config/models/bimorph.yaml), CPU us per sample of ``process()``, beside the
   project's 10-operator PI inverse on the same reference in the same run, its
   ``process()`` (a vectorised play scan) and its ``step()`` loop (one Python call per
   sample): the ratios are the figures, the microseconds depend on the machine.
2. 40 000 samples (40 s at 1 kHz) of a 0.5 Hz cosine on a 40-step staircase, 0..130 um:
CPU time of the inverse's process() (closed-form steps, and Brent's method on the
staircase's jumps) and of the forward model's process(), median [min, max] of the
repeats, and a digest of the inverse's output (the same digest on two commits: the same
values bit for bit).  The figures depend on the machine's load: it is printed with them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import hashlib
import time
from pathlib import Path

import numpy as np

from piezo_openloop.core.hysteresis.bouc_wen import BoucWenHysteresis
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii
from piezo_openloop.params.files import load_params

MODEL = "config/models/bimorph.yaml"


def cpu_times(fn, arg: np.ndarray, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """CPU seconds of fn(arg) per call, and the last output."""
    out, times = None, []
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn(arg)
        times.append(time.process_time() - t0)
    return np.array(times), out


def per_sample(repeats: int) -> None:
    """Part 1: us per sample of the Bouc-Wen inverse and of a PI inverse, and the ratios."""
    root = Path(__file__).resolve().parents[1]
    params = load_params(root / MODEL)["hysteresis"]
    inverse = BoucWenHysteresis.from_params(params).inverse()
    thresholds = np.linspace(0.0, 90.0, 10)  # V
    weights = np.r_[1.0, np.full(9, 0.08)] * 0.8e-6  # m/V
    pi_inverse = PrandtlIshlinskii(thresholds, weights).inverse()
    k = np.arange(100_000)
    noise = 0.1e-6 * np.random.default_rng(2026).standard_normal(k.size)
    y = 60e-6 * 2.0 * np.abs((k / 1000.0) % 1.0 - 0.5) + noise

    def bw(target: np.ndarray) -> np.ndarray:
        inverse.reset()
        return inverse.process(target)

    def pi_process(target: np.ndarray) -> np.ndarray:
        pi_inverse.reset()
        return pi_inverse.process(target)

    def pi_step(target: np.ndarray) -> np.ndarray:
        pi_inverse.reset()
        step = pi_inverse.step
        return np.array([step(v) for v in target.tolist()])

    us = {}
    for name, fn in (("bouc_wen", bw), ("pi_process", pi_process), ("pi_step", pi_step)):
        times, out = cpu_times(fn, y, repeats)
        us[name] = 1e6 * float(np.median(times)) / y.size
        if name == "bouc_wen":
            digest = hashlib.sha1(out.tobytes()).hexdigest()[:12]
    print(f"load average {os.getloadavg()[0]:.1f}; 100 000 samples, triangle + noise, {MODEL}")
    print(f"  {'bouc_wen inverse process()':28s} {us['bouc_wen']:6.3f} us/sample  sha1 {digest}")
    for name in ("pi_process", "pi_step"):
        ratio = us["bouc_wen"] / us[name]
        label = f"PI inverse {name[3:]}()"
        print(f"  {label:28s} {us[name]:6.3f} us/sample  bouc_wen / it {ratio:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    per_sample(args.repeats)
    model = BoucWenHysteresis(
        0.02, 0.005, [1e-7, 1.1e-6, -2e-7, 1e-9, 2e-9, -1e-9], max_step_v=0.5, x_range=(-10, 150)
    )
    t = np.arange(40000) * 1e-3
    y = 50e-6 * (1 - np.cos(2 * np.pi * 0.5 * t)) + np.repeat(np.linspace(0, 30e-6, 40), 1000)
    inverse = model.inverse()

    def run_inverse(target: np.ndarray) -> np.ndarray:
        inverse.reset()
        return inverse.process(target)

    def run_model(x: np.ndarray) -> np.ndarray:
        model.reset()
        return model.process(x)

    print(f"load average {os.getloadavg()[0]:.1f}; CPU s per 40 000 samples, median [min, max]")
    t_inv, x = cpu_times(run_inverse, y, args.repeats)
    t_fwd, back = cpu_times(run_model, x, args.repeats)
    digest = hashlib.sha1(x.tobytes()).hexdigest()[:12]
    print(f"inverse  {np.median(t_inv):.3f} [{t_inv.min():.3f}, {t_inv.max():.3f}]  sha1 {digest}")
    print(f"forward  {np.median(t_fwd):.3f} [{t_fwd.min():.3f}, {t_fwd.max():.3f}]")
    print(f"forward(inverse(y)) - y: max {np.max(np.abs(back - y)):.2e} m")


if __name__ == "__main__":
    main()
