"""Bag replay analysis (``piezo-openloop replay``): a recorded reference (or the recorded
drive) played again through the chain, and the result compared with the recording,
sample for sample.  No ROS here: offline the blocks are those ``simulate`` runs
(:func:`~piezo_openloop.graph.simulate.open_loop_chain` and the plant simulator);
through the graph, :mod:`piezo_openloop.cli.replay` runs the node graph.

The run is the one recorded: the bag's RunInfo ``config_yaml`` (the resolved parameters
of every node) with, for ``--model M``, the three stages' model replaced by ``M``.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.errors import CommandError
from piezo_openloop.graph.chain import build_plant
from piezo_openloop.graph.runconfig import RunParams, resolve_run
from piezo_openloop.io import RunData
from piezo_openloop.params.resources import resolve_config
from piezo_openloop.registry import STAGES
from piezo_openloop.signals import SIGNAL_UNITS

#: the replay's source signal (``--from``) and the signals that follow it
SOURCES = {
    "reference": (
        "shaped_reference",
        "creep_compensated_reference",
        "voltage_command",
        "drive_voltage",
        "displacement",
    ),
    "drive": ("displacement",),
}
#: the model prefix each stage reads (``--model`` replaces these)
MODEL_PREFIXES = {
    "input_shaper": "shaper",
    "creep_compensator": "creep",
    "hysteresis_inverse": "hysteresis",
}


@dataclass
class SignalDifference:
    """Replayed minus recorded, over the samples both have (``compared``)."""

    signal: str
    unit: str
    compared: int
    max_abs: float
    rms: float


@dataclass
class ReplayReport:
    bag: str
    source: str
    model: str
    mode: str
    channel: str
    samples: int
    differences: list[SignalDifference] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "from": self.source,
            "model": self.model,
            "mode": self.mode,
            "channel": self.channel,
            "samples": self.samples,
            "signals": {
                d.signal: {
                    "unit": d.unit,
                    "compared": d.compared,
                    "max_abs": d.max_abs,
                    "rms": d.rms,
                }
                for d in self.differences
            },
        }

    def table(self) -> str:
        """One line per signal: max and RMS difference (SI units), samples compared."""
        lines = [
            f"replay of {self.bag} ({self.mode}, from {self.source}, model {self.model}, "
            f"channel {self.channel}, {self.samples} samples): replayed - recorded",
            f"  {'signal':30s} {'unit':4s} {'max |diff|':>12s} {'rms':>12s} {'compared':>9s}",
        ]
        for d in self.differences:
            lines.append(
                f"  {d.signal:30s} {d.unit:4s} {d.max_abs:12.4g} {d.rms:12.4g} {d.compared:9d}"
            )
        return "\n".join(lines)


def recorded_run(recorded: RunData) -> RunParams:
    """The run the bag was recorded with: RunInfo ``config_yaml`` resolved again."""
    text = str(recorded.run_info.get("config_yaml", "") or "")
    if not text.strip():
        raise CommandError(
            f"{recorded.source}: the bag's RunInfo holds no configuration (config_yaml); "
            "replay needs the run's parameters"
        )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "recorded_run.yaml"
        path.write_text(text, encoding="utf-8")
        return resolve_run(path, None)


def with_model(run: RunParams, model: str | Path) -> RunParams:
    """``run`` with every stage's model from ``model`` (a model params file, or a name in
    config/models/): inline model parameters and per-channel model files dropped."""
    path = resolve_config(model, "models")
    out = {node: dict(params) for node, params in run.items()}
    for stage, prefix in MODEL_PREFIXES.items():
        params = {k: v for k, v in out[stage].items() if not k.startswith(f"{prefix}.")}
        params["model_file"] = str(path.resolve())
        params["channel_model_files"] = [""]
        out[stage] = params
    return out


def trimmed(recorded: RunData, source: str = "reference") -> RunData:
    """``recorded`` up to the last sample of its ``source`` signal: the samples after it
    (the driver's ramp to its safe state after the run, when its watchdog made it) are
    not the run's."""
    name = "reference" if source == "reference" else "drive_voltage"
    values = getattr(recorded, name)
    if values is None or values.size == 0:
        return recorded
    finite = np.flatnonzero(np.isfinite(values))
    end = int(finite[-1]) + 1 if finite.size else 0
    return recorded if end == values.size else recorded.select(slice(0, end))


def source_signal(recorded: RunData, source: str) -> np.ndarray:
    name = "reference" if source == "reference" else "drive_voltage"
    values = getattr(recorded, name)
    if values is None or values.size == 0:
        raise CommandError(f"{recorded.source}: the bag has no {name} to replay")
    missing = int(np.count_nonzero(~np.isfinite(values)))
    if missing:
        raise CommandError(
            f"{recorded.source}: {name} has {missing} missing samples; a replay needs "
            "every sample of its source"
        )
    return np.asarray(values, dtype=float)


def replay_offline(recorded: RunData, run: RunParams, source: str = "reference") -> RunData:
    """The recorded ``source`` through the blocks ``simulate`` runs, for the bag's
    channel: the stages and the driver (``reference``) and the plant simulator."""
    if source not in SOURCES:
        raise CommandError(f"--from {source}: expected one of {', '.join(SOURCES)}")
    if "pi_controller" in run:
        raise CommandError("replay: a closed-loop run is not replayed (no open-loop chain)")
    from piezo_openloop.graph.simulate import open_loop_chain

    channels = list(run["reference_generator"]["channels"])
    channel = channels.index(recorded.channel) if recorded.channel in channels else 0
    x = source_signal(recorded, source)
    signals: dict[str, np.ndarray] = {}
    if source == "reference":
        signals = open_loop_chain(run, x, channel)
        drive = signals["drive_voltage"]
    else:
        drive = x
    if recorded.displacement is not None and "plant_simulator" in run:
        plant = build_plant(run["plant_simulator"], channel)
        signals["displacement"] = np.asarray(plant.simulate(drive)["measured"], dtype=float)
    return RunData(
        time=recorded.time,
        reference=recorded.reference,
        drive_voltage=drive,
        channel=recorded.channel,
        sample_rate_hz=recorded.sample_rate_hz,
        t0_ns=recorded.t0_ns,
        **{k: v for k, v in signals.items() if k != "drive_voltage"},
    )


def difference(signal: str, replayed: np.ndarray, recorded: np.ndarray) -> SignalDifference:
    """Sample k against sample k, over the samples both have (finite in both)."""
    n = min(replayed.size, recorded.size)
    a, b = np.asarray(replayed[:n], float), np.asarray(recorded[:n], float)
    both = np.isfinite(a) & np.isfinite(b)
    d = a[both] - b[both]
    unit = SIGNAL_UNITS[signal]
    if d.size == 0:
        return SignalDifference(signal, unit, 0, math.nan, math.nan)
    return SignalDifference(
        signal, unit, int(d.size), float(np.max(np.abs(d))), float(np.sqrt(np.mean(d * d)))
    )


def compare(recorded: RunData, replayed: RunData, signals: Sequence[str]) -> list[SignalDifference]:
    """Per signal of ``signals`` that both runs hold: the replayed minus the recorded."""
    out = []
    for signal in signals:
        a, b = getattr(replayed, signal, None), getattr(recorded, signal, None)
        if a is not None and b is not None:
            out.append(difference(signal, a, b))
    return out


def report(
    recorded: RunData,
    replayed: RunData,
    source: str,
    model: str,
    mode: str,
) -> ReplayReport:
    return ReplayReport(
        bag=recorded.source,
        source=source,
        model=model,
        mode=mode,
        channel=recorded.channel,
        samples=int(recorded.time.size),
        differences=compare(recorded, replayed, SOURCES[source]),
    )


def stage_models(run: Mapping[str, Mapping[str, Any]]) -> str:
    """What the stages ran, for the report: their model files (or inline / bypassed)."""
    files = []
    for stage in STAGES:
        p = run[stage]
        if not p.get("enabled", True):
            files.append("bypassed")
        else:
            files.append(Path(str(p.get("model_file", "") or "inline")).name)
    return "recorded (" + ", ".join(dict.fromkeys(files)) + ")"
