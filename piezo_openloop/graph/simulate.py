"""The node graph's chain offline (no ROS): the same blocks, the same samples.

reference -> input shaper -> creep compensator -> hysteresis inverse -> driver -> plant,
built by :mod:`piezo_openloop.graph.chain` from the resolved run parameters, so a topic-level
run and this offline run of the same configuration agree sample for sample.

- :func:`simulate_chunks` streams a run: the scenario generated as it goes
  (:func:`~piezo_openloop.core.reference.reference_chunks`), every block carrying its
  state from one chunk to the next, so memory does not grow with the duration and the
  samples equal those of the whole run in one array;
- :func:`simulate_to_bag` writes that stream to a bag as it comes (``simulate``), and
  stops at the next chunk on SIGINT, SIGTERM or SIGHUP with the bag finalized;
- :func:`simulate_run` / :func:`simulate_channels` give the whole run as arrays;
- :func:`open_loop_chain` runs the stages and the driver on an array (the
  ``feedforward`` command's whole work).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.reference import CHUNK_SAMPLES, reference_chunks, stamp_offsets_ns
from piezo_openloop.errors import CommandError, Interrupted
from piezo_openloop.graph.chain import BUILDERS, build_driver, build_plant
from piezo_openloop.graph.runconfig import RunParams
from piezo_openloop.io import RunData
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import NODES, STAGES

#: the signal (topic basename, RunData field) each open-loop stage publishes
STAGE_OUTPUTS = {s: NODES[s].publishes[0] for s in STAGES}

#: most samples a run may have where it is held in memory whole (a lab CSV output, the
#: offline closed loop): 1e7 samples, about 0.5 GB of arrays; a bag streams, unbounded
MAX_IN_MEMORY_SAMPLES = 10_000_000


def _chain(run: RunParams, channel: int) -> list[StreamingBlock]:
    """Fresh blocks of one channel, as its nodes build them: the stages, the driver."""
    blocks = [BUILDERS[stage](run[stage], channel) for stage in STAGES]
    return [*blocks, build_driver(run["actuator_driver"])]


def _through(blocks: Sequence[StreamingBlock], reference: np.ndarray) -> dict[str, np.ndarray]:
    """One slice through the stages and the driver (state carried on in the blocks)."""
    x = np.asarray(reference, dtype=float)
    out: dict[str, np.ndarray] = {}
    for stage, block in zip(STAGES, blocks, strict=False):
        x = block.process(x)
        out[STAGE_OUTPUTS[stage]] = x
    out["drive_voltage"] = blocks[-1].process(x)
    return out


def open_loop_chain(
    run: RunParams, reference: Sequence[float] | np.ndarray, channel: int = 0
) -> dict[str, np.ndarray]:
    """The open-loop chain of a resolved run on channel ``channel``'s reference (m),
    offline (each channel may have its own model files).

    The stages (input shaper, creep compensator, hysteresis inverse; a bypassed stage
    passes its input on) and the actuator driver, each a fresh block built from the
    run's parameters as its node builds it, run in chain order.  Returns the signal
    after each, by topic name: ``shaped_reference``, ``creep_compensated_reference``
    (m), ``voltage_command`` and ``drive_voltage`` (V).
    """
    return _through(_chain(run, channel), np.asarray(reference, dtype=float))


def simulate_chunks(
    run: RunParams,
    t0_ns: int = 0,
    channels: Sequence[int] | None = None,
    chunk: int = CHUNK_SAMPLES,
) -> Iterator[list[RunData]]:
    """A resolved open-loop run as it streams: for each ``chunk`` consecutive samples,
    one RunData per channel (``channels``: their indices, default all; each with its own
    models and plant, seed + channel), ``time`` from the start of the run (s), stamps
    t0_ns + k / fs (exact ns grid).  Concatenated, the chunks equal the whole run
    computed in one array, sample for sample (test/graph/test_streaming.py)."""
    if "pi_controller" in run:
        raise ValueError("simulate_chunks: a closed-loop run is simulated whole (simulate_run)")
    gen = run["reference_generator"]
    fs = gen["sample_rate_hz"]
    names = gen["channels"]
    picked = list(range(len(names)) if channels is None else channels)
    chains = [(c, _chain(run, c), build_plant(run["plant_simulator"], c)) for c in picked]
    for k0, reference in reference_chunks(subtree(gen, "scenario"), fs, chunk):
        time = stamp_offsets_ns(reference.size, fs, first=k0) * 1e-9
        out = []
        for c, blocks, plant in chains:
            signals = _through(blocks, reference)
            drive = signals.pop("drive_voltage")
            sim = plant.simulate(drive)
            out.append(
                RunData(
                    time=time,
                    reference=reference,
                    drive_voltage=drive,
                    displacement=sim["measured"],
                    temperature=sim["temperature"],
                    channel=names[c],
                    sample_rate_hz=fs,
                    t0_ns=t0_ns,
                    **signals,
                )
            )
        yield out


def _joined(parts: list[RunData]) -> RunData:
    first = parts[0]
    return RunData(
        time=np.concatenate([p.time for p in parts]),
        **{s: np.concatenate([getattr(p, s) for p in parts]) for s in first.signals()},
        channel=first.channel,
        sample_rate_hz=first.sample_rate_hz,
        t0_ns=first.t0_ns,
    )


def simulate_channels(run: RunParams, t0_ns: int = 0) -> list[RunData]:
    """Every channel of a resolved run (``channels``), each with its own models
    (``channel_model_files``) and plant (``channel_presets``, seed + channel), whole."""
    names = run["reference_generator"]["channels"]
    if "pi_controller" in run:
        return [simulate_run(run, t0_ns, channel) for channel in range(len(names))]
    chunks = list(simulate_chunks(run, t0_ns))
    if not chunks:
        raise ValueError("simulate: the scenario has no samples")
    return [_joined([c[i] for c in chunks]) for i in range(len(names))]


def simulate_run(run: RunParams, t0_ns: int = 0, channel: int = 0) -> RunData:
    """Simulate one channel of a resolved run, whole; stamps t0_ns + k / fs (exact ns
    grid).  A closed-loop run (a ``pi_controller`` node) is the sampled PI loop instead."""
    if "pi_controller" in run:
        from piezo_openloop.graph.closed_loop import simulate_pi_run

        data = simulate_pi_run(run, run["pi_controller"], channel)
        data.t0_ns = int(t0_ns)
        return data
    chunks = [c[0] for c in simulate_chunks(run, t0_ns, channels=[channel])]
    if not chunks:
        raise ValueError("simulate: the scenario has no samples")
    return _joined(chunks)


def check_in_memory(n: int, what: str) -> None:
    """CommandError (one line) when a run of ``n`` samples is to be held whole in
    memory (``what``: which output) and is above :data:`MAX_IN_MEMORY_SAMPLES`."""
    if n > MAX_IN_MEMORY_SAMPLES:
        raise CommandError(
            f"{what} holds the run in memory: {n} samples is above the bound of "
            f"{MAX_IN_MEMORY_SAMPLES} (write a bag, which streams, or shorten the scenario)"
        )


# ---------------------------------------------------------------- streaming to a bag


@dataclass
class StreamResult:
    """What :func:`simulate_to_bag` did: samples simulated per channel (all written,
    but for the last chunk when stopped), channels, rate (Hz), the drive samples of
    channel 0 at each driver limit, the stop signal (None: the run ended)."""

    samples: int = 0
    channels: list[str] = field(default_factory=list)
    sample_rate_hz: float = 0.0
    at_limit: dict[str, int] = field(default_factory=lambda: {"v_min": 0, "v_max": 0})
    stopped_by: int | None = None
    bag_written: bool = False

    def saturation_shares(self) -> dict[str, float]:
        """Share (0..1) of the drive samples at each limit (core.metrics' definition)."""
        n = max(self.samples, 1)
        return {k: v / n for k, v in self.at_limit.items()}


class _StopRequests:
    """SIGINT, SIGTERM and SIGHUP to a streaming run: :class:`Interrupted` at once while
    it computes, a flag while it writes (the writer asks it between flushes), so a bag
    is never left with half a record; the first signal counts, later ones are ignored.
    Outside the main thread nothing is installed."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._deferring = False

    def __call__(self) -> bool:
        return self.signum is not None

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """A signal in this block only sets the flag."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False

    @contextlib.contextmanager
    def installed(self) -> Iterator[_StopRequests]:
        from piezo_openloop.graph.procs import STOP_SIGNALS

        if threading.current_thread() is not threading.main_thread():
            yield self
            return

        def on_signal(signum: int, frame: Any) -> None:
            if self.signum is not None:
                return
            self.signum = signum
            if not self._deferring:
                raise Interrupted(signum)

        saved = {sig: signal.signal(sig, on_signal) for sig in STOP_SIGNALS}
        try:
            yield self
        finally:
            for sig, handler in saved.items():
                signal.signal(sig, handler)


def simulate_to_bag(
    run: RunParams,
    out: str | Path,
    storage: str = "mcap",
    run_info: dict[str, Any] | None = None,
    t0_ns: int = 0,
    chunk: int = CHUNK_SAMPLES,
) -> StreamResult:
    """Simulate a resolved run into a new bag as it streams (open loop: chunk by chunk;
    a closed-loop run whole, at most :data:`MAX_IN_MEMORY_SAMPLES`), in the message form
    of the graph's recorder (``samples_per_message``).  A stop signal ends the run at
    once while a chunk is computed, at the next flush (64 kB) while it is written: the
    bag is finalized with what was written and ``stopped_by`` names the signal.  Any
    error removes the bag."""
    from piezo_openloop.core.metrics import SATURATION_TOLERANCE_V
    from piezo_openloop.core.reference import sample_count
    from piezo_openloop.io.bag_writer import RunBagWriter
    from piezo_openloop.io.runinfo import typestore

    gen = run["reference_generator"]
    per_message = int(run["recorder"]["samples_per_message"]) if "recorder" in run else 1
    chunk = per_message * math.ceil(chunk / per_message)  # messages as the whole run's
    driver = run["actuator_driver"]
    lo = driver["limits.v_min"] + SATURATION_TOLERANCE_V
    hi = driver["limits.v_max"] - SATURATION_TOLERANCE_V
    result = StreamResult(channels=list(gen["channels"]), sample_rate_hz=gen["sample_rate_hz"])
    if "pi_controller" in run:
        check_in_memory(
            sample_count(subtree(gen, "scenario"), gen["sample_rate_hz"]), "a closed-loop run"
        )
        stream: Iterator[list[RunData]] = iter([simulate_channels(run, t0_ns)])
    else:
        stream = simulate_chunks(run, t0_ns, chunk=chunk)
    writer = RunBagWriter(out, storage, samples_per_message=per_message)
    stop = _StopRequests()
    with stop.installed():
        try:
            typestore()  # built here (0.4 s), where a stop signal interrupts it, not in open()
            for i, runs in enumerate(stream):  # computing: a stop signal raises here
                with stop.deferred():  # writing: a stop signal ends it at a flush
                    if i == 0:
                        writer.open(runs, run_info)
                    written = writer.write(runs, stop)
                drive = runs[0].drive_voltage
                result.at_limit["v_min"] += int(np.count_nonzero(drive <= lo))
                result.at_limit["v_max"] += int(np.count_nonzero(drive >= hi))
                result.samples += drive.size
                if not written or stop():
                    break
        except Interrupted:
            pass  # stop.signum is set: the bag is finalized with what was written
        except BaseException:
            with stop.deferred():
                writer.abort()
            raise
        with stop.deferred():
            writer.close()
    result.stopped_by = stop.signum
    result.bag_written = writer.messages > 0
    return result
