"""Per-sample cost of the compensation chain's streaming blocks (CPython, one core).

Run:  .venv/bin/python benchmarks/bench_chain.py

Prints, for the PI inverse (hysteresis compensator) with 7 and 16 operators and the
shaped PI inverse of the default bimorph model (config/models/bimorph.yaml), the
per-sample cost of ``step()`` (median and p90 over repeated timing runs, in us) and the
batch throughput of ``process()`` (samples/s; the shaped PI inverse's process runs step
per sample, so it is timed on a shorter batch); then the same for the full chain
input shaper (ZVD) -> creep compensator (linear form, 3 Kelvin-Voigt elements, and the
log form) -> hysteresis inverse.  Target: full chain < 50 us/sample.
"""

from __future__ import annotations

import time

import numpy as np

from piezo_openloop.core.block import Series, StreamingBlock
from piezo_openloop.core.creep import (
    KelvinVoigtCreep,
    LinearCreepCompensator,
    LogCreepCompensator,
)
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.core.shaping import InputShaper, zvd_shaper
from piezo_openloop.params.files import load_params
from piezo_openloop.params.resources import config_dir

SAMPLE_PERIOD = 1e-4  # s (10 kHz)
RUNS = 60
SAMPLES_PER_RUN = 2000
BATCH_SAMPLES = 1_000_000
SHAPED_BATCH_SAMPLES = 100_000


def reference(n: int) -> np.ndarray:
    """A 0..100 um reference with many reversals (m)."""
    t = np.arange(n) * SAMPLE_PERIOD
    return 50e-6 * (1 + 0.8 * np.sin(2 * np.pi * 7 * t) + 0.2 * np.sin(2 * np.pi * 131 * t))


def pi_model(n_operators: int) -> PrandtlIshlinskii:
    r = np.linspace(0.0, 90.0, n_operators + 1)[:-1]  # V
    w = np.r_[0.8e-6, 0.4e-6 * np.exp(-r[1:] / 30.0) / n_operators * 7]  # m/V
    return PrandtlIshlinskii(r, w)


def time_step(block: StreamingBlock, u: np.ndarray) -> tuple[float, float]:
    """(median, p90) per-sample cost of block.step in us over RUNS runs."""
    samples = [float(v) for v in u[:SAMPLES_PER_RUN]]
    step = block.step
    per_sample = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        for v in samples:
            step(v)
        per_sample.append((time.perf_counter() - t0) / len(samples) * 1e6)
    return float(np.median(per_sample)), float(np.percentile(per_sample, 90))


def time_process(block: StreamingBlock, u: np.ndarray) -> float:
    """Batch throughput of block.process in samples/s (best of 3)."""
    best = np.inf
    for _ in range(3):
        block.reset()
        t0 = time.perf_counter()
        block.process(u)
        best = min(best, time.perf_counter() - t0)
    return u.size / best


def shaped_pi() -> HysteresisCompensator:
    """The shaped PI of the default bimorph model (identified, ``make models``)."""
    tree = load_params(config_dir() / "models" / "bimorph.yaml")["hysteresis"]
    return HysteresisCompensator.from_params(tree)


def shaper() -> InputShaper:
    """ZVD of a 500 Hz mode, zeta 0.05 (impulses 1 ms apart, on the 10 kHz grid)."""
    wn, zeta = 2 * np.pi * 500.0, 0.05
    amps, times = zvd_shaper(wn, zeta)
    return InputShaper(amps, times, SAMPLE_PERIOD, wn=wn, zeta=zeta)


def linear_creep() -> LinearCreepCompensator:
    model = KelvinVoigtCreep(1.0, [0.02, 0.015, 0.01], [1.0, 15.0, 150.0], SAMPLE_PERIOD)
    return LinearCreepCompensator.from_model(model)


def log_creep() -> LogCreepCompensator:
    """u0(d) = d, lam_u(d) = 0.0419: the bimorph paper's constant creep rate."""
    return LogCreepCompensator([1.0, 0.0], [0.0419], SAMPLE_PERIOD, 0.05)


def row(label: str, block: StreamingBlock, u: np.ndarray) -> float:
    med, p90 = time_step(block, u)
    rate = time_process(block, u)
    print(f"{label[:52]:<52} {med:9.2f} us {p90:7.2f} us {rate:10.3g} S/s")
    return p90


def main() -> None:
    u = reference(BATCH_SAMPLES)
    print(
        f"CPython per-sample cost, {RUNS} runs x {SAMPLES_PER_RUN} samples; batch of "
        f"{BATCH_SAMPLES} samples\n"
    )
    print(f"{'block':<52} {'step median':>12} {'step p90':>10} {'process':>14}")
    for n in (7, 16):
        row(f"PI inverse, {n} operators", HysteresisCompensator(pi_model(n)), u)
    u_shaped = u[:SHAPED_BATCH_SAMPLES]
    n_shaped = len(shaped_pi().model.thresholds)
    row(f"shaped PI inverse, {n_shaped} operators (bimorph model)", shaped_pi(), u_shaped)
    row("InputShaper (ZVD, 3 impulses)", shaper(), u)
    row("LinearCreepCompensator (3 elements)", linear_creep(), u)
    row("LogCreepCompensator (16-element log kernel)", log_creep(), u)
    for creep_name, make_creep in (("linear creep", linear_creep), ("log creep", log_creep)):
        for n in (7, 16):
            chain = Series([shaper(), make_creep(), HysteresisCompensator(pi_model(n))])
            p90 = row(f"shaper -> {creep_name} -> PI inverse ({n})", chain, u)
            verdict = "meets" if p90 < 50.0 else "MISSES"
            print(f"{'':<52} {verdict} the 50 us/sample target (p90)")
        chain = Series([shaper(), make_creep(), shaped_pi()])
        p90 = row(f"shaper -> {creep_name} -> shaped PI inverse", chain, u_shaped)
        verdict = "meets" if p90 < 50.0 else "MISSES"
        print(f"{'':<52} {verdict} the 50 us/sample target (p90)")


if __name__ == "__main__":
    main()
