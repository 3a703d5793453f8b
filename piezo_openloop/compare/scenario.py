"""What kind of run this is, and where its steps and reversals are.

The kind decides which docs/models.md s.6 figures make sense for a run:

- ``step``: step and staircase references (overshoot, settling, creep over each hold);
- ``periodic``: triangle, sine, single-frequency multisine (a sine about its offset) and
  piecewise-linear references (hysteresis loop, error per branch);
- ``sweep``: chirp, multisine or stepped-sine references (harmonic response, resonance);
- ``hold``: a constant reference (creep drift over the record).

The kind comes from the configuration snapshot in ``run_info['config_yaml']`` (the
``scenario.type`` of the reference generator) when present, else from
``run_info['scenario']`` when it names a scenario type, else from the reference's shape.
Plain numpy; no ROS import.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core.reference import SCENARIO_TYPES
from piezo_openloop.params.files import ParamsError, load_params, parse_params
from piezo_openloop.registry import STAGES

KINDS = ("step", "periodic", "sweep", "hold")
KIND_OF_TYPE: dict[str, str] = {
    "step": "step",
    "staircase": "step",
    "triangle": "periodic",
    "sine": "periodic",
    "chirp": "sweep",
    "multisine": "sweep",
    "piecewise_linear": "periodic",
    "hold": "hold",
}


@dataclass
class Scenario:
    """The scenario of one run.

    Attributes:
        kind: one of :data:`KINDS`.
        type: the reference scenario type (``core.reference.SCENARIO_TYPES``), or "" when
            the kind was found from the reference's shape.
        source: "config" (configuration snapshot), "run_info" (scenario name) or
            "reference shape".
        params: the ``scenario.*`` parameters of the reference generator (nested), {} when
            there is no configuration snapshot.
    """

    kind: str
    type: str = ""
    source: str = "reference shape"
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "type": self.type, "source": self.source}


def config_snapshot(run_info: Mapping[str, Any], node: str) -> dict[str, Any] | None:
    """Nested parameters of ``node`` in the run's configuration snapshot, or None."""
    text = str(run_info.get("config_yaml", "") or "")
    if not text.strip():
        return None
    try:
        return parse_params(text, node, source="run_info.config_yaml")
    except (ParamsError, ValueError, TypeError, AttributeError):
        return None


def scenario_from_run_info(run_info: Mapping[str, Any]) -> Scenario | None:
    """The scenario named by the run's configuration snapshot or scenario name, or None."""
    gen = config_snapshot(run_info, "reference_generator")
    if gen and isinstance(gen.get("scenario"), Mapping):
        params = dict(gen["scenario"])
        kind_type = str(params.get("type", ""))
        if kind_type in KIND_OF_TYPE:
            kind = KIND_OF_TYPE[kind_type]
            if kind_type == "multisine" and len(params.get("frequencies_hz", []) or []) == 1:
                kind = "periodic"  # one component: a sine, not a sweep
            return Scenario(kind, kind_type, "config", params)
    name = Path(str(run_info.get("scenario", "") or "")).stem.lower()
    # longest first: "staircase" before "step" is not an issue, but "multisine" > "sine"
    for kind_type in sorted(SCENARIO_TYPES, key=len, reverse=True):
        if kind_type in name:
            return Scenario(KIND_OF_TYPE[kind_type], kind_type, "run_info")
    return None


def _change_tolerance(reference: np.ndarray) -> float:
    scale = max(float(np.ptp(reference)), float(np.max(np.abs(reference))), 1e-300)
    return 1e-9 * scale


def step_indices(reference: np.ndarray, min_flat: int = 10) -> np.ndarray:
    """Indices of the first sample at each new level of a piecewise-constant reference.

    A change of ``reference`` counts as a step when the reference then stays flat for at
    least ``min_flat`` samples; returns an empty array when the reference is not
    piecewise constant (any two changes closer than ``min_flat`` samples) or constant.
    """
    r = np.asarray(reference, dtype=float)
    if r.size < 2:
        return np.empty(0, dtype=int)
    change = np.flatnonzero(np.abs(np.diff(r)) > _change_tolerance(r)) + 1
    if change.size == 0:
        return change
    gaps = np.diff(np.append(change, r.size))
    if np.any(gaps < min_flat):
        return np.empty(0, dtype=int)
    return change


def reversal_indices(reference: np.ndarray) -> np.ndarray:
    """Indices of the samples where the reference changes direction (its extremes)."""
    r = np.asarray(reference, dtype=float)
    d = np.diff(r)
    moving = np.flatnonzero(np.abs(d) > _change_tolerance(r))
    if moving.size < 2:
        return np.empty(0, dtype=int)
    sign = np.sign(d[moving])
    turn = np.flatnonzero(sign[1:] != sign[:-1])
    # the extreme is the sample after the last move in the old direction
    return moving[turn] + 1


def is_sweep(time: np.ndarray, reversals: np.ndarray, spread: float = 1.5) -> bool:
    """True when the half periods between reversals vary by more than ``spread`` times."""
    if reversals.size < 4:
        return False
    half = np.diff(np.asarray(time, dtype=float)[reversals])
    return bool(np.max(half) > spread * np.min(half))


def kind_from_shape(time: np.ndarray, reference: np.ndarray, sample_rate_hz: float) -> str:
    """The kind (:data:`KINDS`) of a run from its reference samples (m) alone."""
    r = np.asarray(reference, dtype=float)
    if r.size < 2 or np.all(np.abs(np.diff(r)) <= _change_tolerance(r)):
        return "hold"
    min_flat = max(10, round(0.005 * float(sample_rate_hz or 0.0)))
    if step_indices(r, min_flat).size:
        return "step"
    return "sweep" if is_sweep(time, reversal_indices(r)) else "periodic"


def detect_scenario(
    run_info: Mapping[str, Any],
    time: np.ndarray,
    reference: np.ndarray | None,
    sample_rate_hz: float,
) -> Scenario | None:
    """The run's scenario: configuration snapshot, scenario name, else reference shape.

    None when there is neither a snapshot nor a scenario name nor a reference.
    """
    found = scenario_from_run_info(run_info)
    if found is not None:
        return found
    if reference is None:
        return None
    return Scenario(kind_from_shape(time, reference, sample_rate_hz))


def sweep_segments(
    time: np.ndarray, reference: np.ndarray, max_segments: int = 60
) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Frequencies (Hz) and (t_start, t_end) windows (s) of a swept reference.

    Consecutive half periods between reversals are grouped (at least two periods per
    window, at most ``max_segments`` windows); each window's frequency is its number of
    periods over its duration.  Input for ``core.metrics.harmonic_response``.
    """
    t = np.asarray(time, dtype=float)
    rev = reversal_indices(reference)
    n_half = rev.size - 1
    if n_half < 4:
        return np.empty(0), []
    group = max(4, 2 * int(np.ceil(n_half / (2 * max_segments))))
    freqs, segments = [], []
    for i in range(0, n_half - group + 1, group):
        ta, tb = float(t[rev[i]]), float(t[rev[i + group]])
        freqs.append(0.5 * group / (tb - ta))
        segments.append((ta, tb))
    return np.asarray(freqs), segments


def chain_description(run_info: Mapping[str, Any]) -> dict[str, str]:
    """Which compensator stages ran: stage -> "off", "on" or the shaper type ("zvd", ...).

    From the configuration snapshot (``enabled``, inline ``shaper.type`` or the model
    file's, when that file can still be read), else from ``stage_names``/``stage_enabled``.
    Stages that cannot be told are "unknown".
    """
    out = dict.fromkeys(STAGES, "unknown")
    names = list(run_info.get("stage_names", []) or [])
    enabled = list(run_info.get("stage_enabled", []) or [])
    for name, on in zip(names, enabled, strict=False):
        if name in out:
            out[name] = "on" if on else "off"
    for stage in STAGES:
        p = config_snapshot(run_info, stage)
        if not p or "enabled" not in p:
            continue
        if not p["enabled"]:
            out[stage] = "off"
            continue
        out[stage] = "on"
        if stage == "input_shaper":
            shaper = p.get("shaper") if isinstance(p.get("shaper"), Mapping) else {}
            kind = str(shaper.get("type", ""))
            model_file = str(p.get("model_file", "") or "")
            if not kind and model_file and Path(model_file).is_file():
                try:
                    kind = str(load_params(model_file).get("shaper", {}).get("type", ""))
                except (ParamsError, AttributeError):
                    kind = ""
            out[stage] = kind or "on"
    return out


def chain_label(chain: Mapping[str, str]) -> str:
    """Short text for a legend: "baseline (stages off)", "shaper zvd + creep + hysteresis"."""
    if all(chain.get(s) == "off" for s in STAGES):
        return "stages off"
    if all(chain.get(s) == "unknown" for s in STAGES):
        return ""
    parts = []
    shaper = chain.get("input_shaper", "unknown")
    if shaper not in ("off", "unknown"):
        parts.append("shaper" if shaper == "on" else f"shaper {shaper}")
    elif shaper == "off":
        parts.append("no shaper")
    for stage, word in (("creep_compensator", "creep"), ("hysteresis_inverse", "hysteresis")):
        if chain.get(stage) == "on":
            parts.append(word)
    return " + ".join(parts)
