"""Per-sample cost of the compensation chain's streaming blocks (CPython, one core).

Run:  .venv/bin/python benchmarks/bench_chain.py [--quick]

1. Block mode (what the nodes run with ``samples_per_message`` B): the chain of the
   default bimorph model (config/models/bimorph.yaml: ZVD shaper -> linear creep
   compensator -> the hysteresis inverse of the class chosen on held-out data)
   and of the 7-operator PI model of bench_graph.py, at 10 kHz, ``process()`` on blocks
   of B = 1 (``step``), 10, 100 samples: us/sample per stage and for the chain, median
   and p10..p90 over repeated runs, in CPU time and wall time, against the issue #16
   target (<= 10 us/sample at B = 100), with the load average.
2. Per block type, the per-sample cost of ``step()`` (median and p90 over repeated
   timing runs, in us) and the batch throughput of ``process()`` (samples/s), for the PI
   inverse with 7 and 16 operators, the bimorph model's hysteresis inverse, the shaper and the
   creep compensators; then the same for the chain shaper -> creep compensator (linear,
   3 elements, or log form) -> hysteresis inverse.  Target: full chain < 50 us/sample.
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
from bench_graph import write_model  # benchmarks/ is the script's folder

from piezo_openloop.core.block import Series, StreamingBlock
from piezo_openloop.core.creep import (
    KelvinVoigtCreep,
    LinearCreepCompensator,
    LogCreepCompensator,
)
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.core.shaping import InputShaper, zvd_shaper
from piezo_openloop.graph.chain import BUILDERS
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.params.files import load_params
from piezo_openloop.params.resources import config_dir
from piezo_openloop.registry import STAGES

SAMPLE_PERIOD = 1e-4  # s (10 kHz)
RUNS = 60
SAMPLES_PER_RUN = 2000
BATCH_SAMPLES = 1_000_000
SHAPED_BATCH_SAMPLES = 100_000
TARGET_US = 10.0  # issue #16: compensator chain per sample, block mode


def chain_stages(model: Path, fs: float) -> list[StreamingBlock]:
    """The three stages as the nodes build them (graph/chain.py) for ``model``."""
    run = resolve_run("default", None, {"*": {"sample_rate_hz": fs}})
    return [BUILDERS[s]({**run[s], "model_file": str(model)}) for s in STAGES]


def block_mode(label: str, model: Path, n: int, repeats: int) -> None:
    """us/sample of each stage and of the chain, process() per block of B."""
    fs = 1.0 / SAMPLE_PERIOD
    t = np.arange(n) / fs
    y = 60e-6 * (0.5 + 0.5 * np.sin(2 * math.pi * 5.0 * t)) + 1e-6 * np.sin(2 * math.pi * 97 * t)
    stages = chain_stages(model, fs)
    inputs = [y]
    for st in stages:  # each stage timed on its real input
        st.reset()
        inputs.append(st.process(inputs[-1]))
    print(f"\n{label}: {n} samples at {fs:g} Hz, {repeats} repeats, load {os.getloadavg()[0]:.1f}")
    print(f"  {'B':>4} {'stage':<22} {'cpu median':>11} {'p10..p90':>16} {'wall median':>12}")
    for b in (1, 10, 100):
        total_cpu = np.zeros(repeats)
        total_wall = np.zeros(repeats)
        for st, u in zip(stages, inputs, strict=False):
            cpu, wall = [], []
            for _ in range(repeats):
                st.reset()
                values = u.tolist()
                c0, w0 = time.process_time(), time.perf_counter()
                if b == 1:
                    step = st.step
                    for v in values:
                        step(v)
                else:
                    for k in range(0, n, b):
                        st.process(u[k : k + b])
                cpu.append((time.process_time() - c0) / n * 1e6)
                wall.append((time.perf_counter() - w0) / n * 1e6)
            total_cpu += cpu
            total_wall += wall
            name = type(getattr(st, "inverse_block", st)).__name__
            p10, p90 = np.percentile(cpu, [10, 90])
            print(
                f"  {b:>4} {name[:22]:<22} {np.median(cpu):8.2f} us {p10:6.2f}..{p90:6.2f} us "
                f"{np.median(wall):9.2f} us"
            )
        p10, p90 = np.percentile(total_cpu, [10, 90])
        med = float(np.median(total_cpu))
        verdict = f"{TARGET_US / med:.1f}x under the {TARGET_US:g} us target" if b > 1 else ""
        print(
            f"  {b:>4} {'chain':<22} {med:8.2f} us {p10:6.2f}..{p90:6.2f} us "
            f"{np.median(total_wall):9.2f} us  {verdict}"
        )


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


def bimorph_model() -> Path:
    return config_dir() / "models" / "bimorph.yaml"


def bimorph_inverse() -> HysteresisCompensator:
    """The hysteresis inverse of the default bimorph model (identified, ``make models``;
    its class is chosen on held-out data)."""
    tree = load_params(bimorph_model())["hysteresis"]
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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="block mode only, fewer repeats")
    args = parser.parse_args()
    n, repeats = (20_000, 3) if args.quick else (50_000, 7)
    block_mode("bimorph model (config/models/bimorph.yaml)", bimorph_model(), n, repeats)
    with tempfile.TemporaryDirectory() as d:
        pi7 = write_model(Path(d) / "pi7.yaml", 1.0 / SAMPLE_PERIOD)
        block_mode("7-operator PI model (bench_graph.py)", pi7, n, repeats)
    if args.quick:
        return
    print()
    u = reference(BATCH_SAMPLES)
    print(
        f"CPython per-sample cost, {RUNS} runs x {SAMPLES_PER_RUN} samples; batch of "
        f"{BATCH_SAMPLES} samples\n"
    )
    print(f"{'block':<52} {'step median':>12} {'step p90':>10} {'process':>14}")
    for n in (7, 16):
        row(f"PI inverse, {n} operators", HysteresisCompensator(pi_model(n)), u)
    u_shaped = u[:SHAPED_BATCH_SAMPLES]
    kind = load_params(bimorph_model())["hysteresis"].get("type", "pi")
    row(f"{kind} inverse (bimorph model)", bimorph_inverse(), u_shaped)
    row("InputShaper (ZVD, 3 impulses)", shaper(), u)
    row("LinearCreepCompensator (3 elements)", linear_creep(), u)
    row("LogCreepCompensator (16-element log kernel)", log_creep(), u)
    for creep_name, make_creep in (("linear creep", linear_creep), ("log creep", log_creep)):
        for n in (7, 16):
            chain = Series([shaper(), make_creep(), HysteresisCompensator(pi_model(n))])
            p90 = row(f"shaper -> {creep_name} -> PI inverse ({n})", chain, u)
            verdict = "meets" if p90 < 50.0 else "MISSES"
            print(f"{'':<52} {verdict} the 50 us/sample target (p90)")
        chain = Series([shaper(), make_creep(), bimorph_inverse()])
        p90 = row(f"shaper -> {creep_name} -> bimorph {kind} inverse", chain, u_shaped)
        verdict = "meets" if p90 < 50.0 else "MISSES"
        print(f"{'':<52} {verdict} the 50 us/sample target (p90)")


if __name__ == "__main__":
    main()
