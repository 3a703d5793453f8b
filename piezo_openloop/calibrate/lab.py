"""A lab's calibration configuration (LAB.yaml, a ROS 2 params file) and the run of one
drive through the graph (no ROS import).

Safety first (issue 24 item 2): the driver's limits (``limits.v_min``, ``limits.v_max``)
must be set in LAB.yaml itself, in a section that applies to ``actuator_driver``; the
schema defaults belong to no actuator.  LAB.yaml names a plant preset (a
``plant_simulator`` section with ``preset``): the drives play on the simulator, lockstep;
otherwise on the lab's own hardware, in real time, the graph without ``plant_simulator``
and the lab's sensor driver publishing ``displacement``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piezo_openloop.errors import CommandError
from piezo_openloop.graph.runconfig import RunParams, resolve_run
from piezo_openloop.params.files import node_fqn, parse_sections, section_matches
from piezo_openloop.params.resources import resolve_config
from piezo_openloop.registry import STAGES

#: lockstep with the simulator: samples in flight at most, in messages
LOCKSTEP_MESSAGES_IN_FLIGHT = 4
#: hardware: the generator gives up this long (s) after the last displacement
HARDWARE_COMPLETION_S = 5.0
#: hardware: wait this long (s) after the graph's subscribers match, before the drive
HARDWARE_SETTLE_S = 1.5
HARDWARE_START_TIMEOUT_S = 60.0  # the generator waits this long for the lab's sensor (s)


@dataclass(frozen=True)
class Lab:
    """LAB.yaml read: its path, whether it names a plant preset (``simulated``), and
    the resolved driver limits (V) and sample rate (Hz)."""

    path: Path
    simulated: bool
    v_min: float
    v_max: float
    fs: float
    max_amplitude_v: float | None
    samples_per_message: int
    sections: dict[str, dict[str, Any]]

    @property
    def v_rest(self) -> float:
        """Rest: 0 V clipped into the limits (identify/plan.py)."""
        return min(max(0.0, self.v_min), self.v_max)


def _applies(sections: dict[str, dict[str, Any]], node: str) -> list[dict[str, Any]]:
    return [p for key, p in sections.items() if section_matches(key, node_fqn(node))]


def _has(params: dict[str, Any], dotted: str) -> bool:
    node: Any = params
    for part in dotted.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, dict) and dotted in node:  # a flat 'limits.v_min' key
            return True
        else:
            return False
    return True


def read_lab(config: str | Path) -> Lab:
    """Read LAB.yaml; a CommandError (one line) unless it sets the driver's limits."""
    path = resolve_config(config)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CommandError(f"--config {config}: cannot read ({exc.strerror})") from None
    sections = parse_sections(text, str(path))
    driver = _applies(sections, "actuator_driver")
    missing = [
        name for name in ("limits.v_min", "limits.v_max") if not any(_has(p, name) for p in driver)
    ]
    if missing:
        raise CommandError(
            f"--config {path}: the driver's {' and '.join(missing)} are not set in it; "
            "calibrate drives the actuator only within limits the lab sets explicitly "
            "(an actuator_driver section with limits: v_min, v_max in V)"
        )
    simulated = any(_has(p, "preset") for p in _applies(sections, "plant_simulator"))
    run = resolve_run(path, None, None)
    drv = run["actuator_driver"]
    amp = float(drv.get("limits.max_amplitude_v") or 0.0)
    if not drv.get("limits.max_frequency_hz"):
        amp = 0.0
    return Lab(
        path=path,
        simulated=simulated,
        v_min=float(drv["limits.v_min"]),
        v_max=float(drv["limits.v_max"]),
        fs=float(run["reference_generator"]["sample_rate_hz"]),
        max_amplitude_v=amp or None,
        samples_per_message=int(run["reference_generator"]["samples_per_message"]),
        sections=sections,
    )


def drive_run(lab: Lab, drive_csv: Path) -> RunParams:
    """The resolved run that plays ``drive_csv`` (``time``, ``voltage``: s, V) through the
    graph with every compensator stage bypassed (the bypassed inverse's gain 1 m/V: the
    CSV's volts reach the driver as they are), with the lab's driver as configured."""
    overrides: dict[str, dict[str, Any]] = {
        stage: {"enabled": False, "model_file": "", "channel_model_files": [""]} for stage in STAGES
    }
    overrides["hysteresis_inverse"]["static_gain_m_per_v"] = 1.0
    gen: dict[str, Any] = {
        "scenario": {
            "type": "csv",
            "file": str(Path(drive_csv).resolve()),
            "column": "voltage",
            "scale": 1.0,
        }
    }
    if lab.simulated:
        gen["pacing"] = "lockstep"
        gen["window"] = LOCKSTEP_MESSAGES_IN_FLIGHT * lab.samples_per_message
    else:
        gen["pacing"] = "realtime"
        # a best-effort sensor may lose samples: the run ends with the drive, and the
        # recorded displacement is checked instead (calibrate.session)
        gen["wait_for_displacement"] = False
        gen["completion_timeout_s"] = HARDWARE_COMPLETION_S
        gen["settle_s"] = HARDWARE_SETTLE_S  # the lab's nodes match the graph meanwhile
        gen["start_timeout_s"] = HARDWARE_START_TIMEOUT_S  # a sensor nobody started: say so
    overrides["reference_generator"] = gen
    run = resolve_run(lab.path, None, overrides)
    if not lab.simulated:
        run.pop("plant_simulator", None)
    else:
        window = max(run["reference_generator"]["window"], 1)
        run["reference_generator"]["window"] = min(window, 100000)
    return run


__all__ = ["Lab", "drive_run", "read_lab"]
