"""Per-sample cost of the compensation chain's streaming blocks (CPython, one core).

Run:  .venv/bin/python benchmarks/bench_chain.py

Prints, for the PI inverse (hysteresis compensator) with 7 and 16 operators, the
per-sample cost of ``step()`` (median and p90 over repeated timing runs, in us) and the
batch throughput of ``process()`` (samples/s); then the same for the full chain
input shaper -> creep compensator -> PI inverse, with whatever of the other stages
exists in this checkout (the missing ones are named).  Target: full chain < 50 us/sample.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import time
from collections.abc import Callable

import numpy as np

from piezo_openloop.core.block import Series, StreamingBlock
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii

SAMPLE_PERIOD = 1e-4  # s (10 kHz)
RUNS = 60
SAMPLES_PER_RUN = 2000
BATCH_SAMPLES = 1_000_000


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


def _creep_modules() -> list:
    """piezo_openloop.core.creep and every importable submodule of it."""
    pkg = importlib.import_module("piezo_openloop.core.creep")
    mods = [pkg]
    for info in pkgutil.iter_modules(getattr(pkg, "__path__", [])):
        try:
            mods.append(importlib.import_module(f"{pkg.__name__}.{info.name}"))
        except Exception:
            continue
    return mods


def _creep_model(mods: list) -> StreamingBlock | None:
    """A 16-element creep model: LogCreepKernel if present, else a KelvinVoigtCreep bank."""
    tau = np.logspace(np.log10(0.05), np.log10(5000.0), 16)  # s
    attempts = (
        ("LogCreepKernel", (1.0, 0.0419, SAMPLE_PERIOD)),
        ("KelvinVoigtCreep", (1.0, np.full(16, 0.01), tau, SAMPLE_PERIOD)),
    )
    for cls_name, args in attempts:
        for mod in mods:
            cls = getattr(mod, cls_name, None)
            if cls is None:
                continue
            try:
                block = cls(*args)
                block.reset()
                block.step(0.0)
                block.reset()
                return block
            except Exception:
                continue
    return None


Factory = Callable[[], StreamingBlock]


def find_creep_compensator() -> tuple[Factory | None, str, StreamingBlock | None]:
    """Look for a creep compensator block in piezo_openloop.core.creep (defensively).

    Returns (factory or None, description, stand-in creep model or None).
    """
    try:
        mods = _creep_modules()
    except Exception as exc:
        return None, f"piezo_openloop.core.creep not importable ({exc})", None
    model = _creep_model(mods)
    if model is None:
        return None, "no creep model or compensator could be built", None
    for mod in mods:
        for name, cls in inspect.getmembers(mod, inspect.isclass):
            if "Compensator" not in name or not issubclass(cls, StreamingBlock):
                continue
            try:
                cls(model).reset()
            except Exception:
                continue
            note = f"{name}({type(model).__name__})"
            return (lambda c=cls: c(_creep_model(mods))), note, None
    note = (
        "no creep compensator class in piezo_openloop.core.creep; "
        f"stand-in: creep model {type(model).__name__} step"
    )
    return None, note, model


def find_shaper() -> tuple[Callable[[], StreamingBlock] | None, str]:
    try:
        shaping = importlib.import_module("piezo_openloop.core.shaping")
        shaper_cls = shaping.InputShaper
    except Exception as exc:
        return None, f"piezo_openloop.core.shaping.InputShaper missing ({exc})"
    # ZVD of a 500 Hz mode, zeta 0.05: impulses Td/2 = 1 ms apart (on the 10 kHz grid)
    m = np.exp(-0.05 * np.pi / np.sqrt(1 - 0.05**2))
    amps = np.array([1.0, 2 * m, m * m]) / (1 + m) ** 2
    times = [0.0, 10 * SAMPLE_PERIOD, 20 * SAMPLE_PERIOD]
    return (lambda: shaper_cls(amps, times, SAMPLE_PERIOD)), "InputShaper (ZVD, 3 impulses)"


def main() -> None:
    u = reference(BATCH_SAMPLES)
    print(
        f"CPython per-sample cost, {RUNS} runs x {SAMPLES_PER_RUN} samples; batch of "
        f"{BATCH_SAMPLES} samples\n"
    )
    print(f"{'block':<48} {'step median':>12} {'step p90':>10} {'process':>14}")
    for n in (7, 16):
        comp = HysteresisCompensator(pi_model(n))
        med, p90 = time_step(comp, u)
        rate = time_process(comp, u)
        print(f"{f'PI inverse, {n} operators':<48} {med:9.2f} us {p90:7.2f} us {rate:10.3g} S/s")

    make_shaper, shaper_note = find_shaper()
    make_creep, creep_note, creep_stand_in = find_creep_compensator()
    for make, note in ((make_shaper, shaper_note), (make_creep, creep_note)):
        if make is not None:
            block = make()
            med, p90 = time_step(block, u)
            rate = time_process(block, u)
            print(f"{note[:48]:<48} {med:9.2f} us {p90:7.2f} us {rate:10.3g} S/s")

    stages = []
    names = []
    if make_shaper is not None:
        stages.append(make_shaper())
        names.append("shaper")
    if make_creep is not None:
        stages.append(make_creep())
        names.append("creep compensator")
    elif creep_stand_in is not None:
        med, p90 = time_step(creep_stand_in, u)
        rate = time_process(creep_stand_in, u)
        label = f"creep stand-in ({type(creep_stand_in).__name__})"
        print(f"{label:<48} {med:9.2f} us {p90:7.2f} us {rate:10.3g} S/s")
        creep_stand_in.reset()
        stages.append(creep_stand_in)
        names.append("creep stand-in")
    for n in (7, 16):
        chain = Series([*stages, HysteresisCompensator(pi_model(n))])
        med, p90 = time_step(chain, u)
        rate = time_process(chain, u)
        label = " -> ".join([*names, f"PI inverse ({n})"])
        print(f"{label[:48]:<48} {med:9.2f} us {p90:7.2f} us {rate:10.3g} S/s")
        verdict = "meets" if p90 < 50.0 else "MISSES"
        print(f"{'':<48} {verdict} the 50 us/sample target (p90)")
    missing = [
        note
        for make, note in ((make_shaper, shaper_note), (make_creep, creep_note))
        if make is None
    ]
    for note in missing:
        print(f"missing from the chain: {note}")


if __name__ == "__main__":
    main()
