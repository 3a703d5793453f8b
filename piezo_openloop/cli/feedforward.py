"""``piezo-openloop feedforward``: the compensator chain and the driver, offline, on a
reference (m) -> the drive CSV (V) a lab plays through its DAQ (docs/interfaces.md
"CLI contract", "The DAQ path").

What a lab can trust (issue 24):

- only the stages the model has run (a hysteresis-only model: no shaper, no creep
  stage); a stage asked for with ``--stages`` that the model lacks is refused, naming
  the ``--stages`` that fits the model;
- the drive passes the lab's driver limits (``--config LAB.yaml``): without ``--config``
  the command refuses, since the shipped default's -30..150 V are the simulated
  bimorph's amplifier, unless told ``--default-limits``;
- the driver block's soft start (docs/models.md s.1 "Soft start") ramps the drive from
  rest, as in ``simulate`` and the node graph, sample for sample;
- a reference whose first sample is not near rest (docs/models.md s.1 "Reference
  frame") and a chain output beyond the driver's limits are warned about, each in one
  line on stderr, with how far.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.errors import CommandError
from piezo_openloop.registry import STAGES

#: the model-file key each stage runs on (identify/model_io.py writes them)
MODEL_KEYS = {
    "input_shaper": "shaper",
    "creep_compensator": "creep",
    "hysteresis_inverse": "hysteresis",
}

#: a first reference sample within this share of the reference's peak |y_r| is at rest
REST_SHARE = 0.01


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="model YAML written by identify")
    p.add_argument("--reference", required=True, help="CSV with time (s), reference (m)")
    p.add_argument("--out", required=True, help="CSV to write: time, reference, voltage")
    limits = p.add_mutually_exclusive_group()
    limits.add_argument(
        "--config",
        default=None,
        help="the lab's run configuration, for the driver limits, slew, guard and soft "
        "start (config/lab_template.yaml); required unless --default-limits",
    )
    limits.add_argument(
        "--default-limits",
        action="store_true",
        help="use the shipped default configuration's driver (-30..150 V: the simulated "
        "bimorph's amplifier) instead of a --config",
    )
    p.add_argument(
        "--stages",
        default=None,
        help="comma-separated stages to apply, the others bypassed (default: the stages "
        "the model has, of input_shaper,creep_compensator,hysteresis_inverse)",
    )


def model_stages(model: Mapping[str, Any]) -> list[str]:
    """The stages, in chain order, whose model the model file holds."""
    return [s for s in STAGES if MODEL_KEYS[s] in model]


def choose_stages(asked: str | None, has: Sequence[str], model_path: str) -> list[str]:
    """The stages to apply: ``asked`` (``--stages``) or, without it, those the model has;
    a CommandError naming the ``--stages`` that fits the model otherwise."""
    fits = ",".join(has)
    if asked is None:
        if not has:
            raise CommandError(
                f"--model {model_path}: holds no stage model (none of "
                f"{', '.join(MODEL_KEYS.values())})"
            )
        return list(has)
    wanted = [s.strip() for s in asked.split(",") if s.strip()]
    unknown = sorted(set(wanted) - set(STAGES))
    if unknown:
        raise CommandError(f"--stages: unknown stage(s) {unknown} (stages: {', '.join(STAGES)})")
    lacking = [s for s in STAGES if s in wanted and s not in has]
    if lacking:
        what = ", ".join(f"{s} (no '{MODEL_KEYS[s]}')" for s in lacking)
        fix = f"--stages {fits}" if has else "another --model"
        raise CommandError(f"--stages: the model {model_path} has no model for {what}; use {fix}")
    return [s for s in STAGES if s in wanted]


def rest_warning(reference: np.ndarray) -> str | None:
    """One line when the reference's first sample (m) is not near rest (0 m), else None."""
    y = np.asarray(reference, dtype=float)
    if y.size == 0:
        return None
    first, peak = float(y[0]), float(np.max(np.abs(y)))
    if abs(first) <= REST_SHARE * peak or peak == 0.0:
        return None
    return (
        f"warning: the reference starts at {first * 1e6:.4g} um, not at rest "
        f"({100 * abs(first) / peak:.3g} % of its peak {peak * 1e6:.4g} um): a reference is "
        "displacement from the actuator's rest, 0 m at 0 V (docs/models.md 'Reference "
        "frame'); the driver's soft start ramps the drive there from rest"
    )


def excess_warning(command: np.ndarray, v_min: float, v_max: float, fs: float) -> str | None:
    """One line when the chain's output (V, before the driver) leaves [v_min, v_max]:
    the share of samples beyond, the largest excess and when; None when it never does."""
    from piezo_openloop.core.metrics import limit_excess

    ex = limit_excess(command, v_min, v_max)
    if ex["count"] == 0:
        return None
    side = "v_max" if ex["side"] > 0 else "v_min"
    limit = v_max if ex["side"] > 0 else v_min
    return (
        f"warning: the chain asks for more than the driver's limits on {100 * ex['share']:.3g} % "
        f"of the samples ({ex['count']} of {ex['samples']}), at most {ex['max_excess_v']:.4g} V "
        f"beyond {side} = {limit:g} V (at t = {ex['index'] / fs:.6g} s); the driver clips "
        "them, and the compensation does not hold there (widen the limits or the range)"
    )


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.cli.saturation import report_saturation
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.graph.simulate import open_loop_chain
    from piezo_openloop.io import read_reference_csv, write_drive_csv
    from piezo_openloop.params.files import load_params

    if args.config is None and not args.default_limits:
        raise CommandError(
            "no --config: give the lab's configuration with its driver limits "
            "(--config LAB.yaml, see config/lab_template.yaml); the shipped default's "
            "-30..150 V belong to the simulated bimorph (--default-limits uses them)"
        )
    ref = read_reference_csv(args.reference)
    if not Path(args.model).is_file():
        raise CommandError(f"--model {args.model}: no such file")
    model = load_params(args.model)
    wanted = choose_stages(args.stages, model_stages(model), args.model)
    overrides: dict[str, dict[str, Any]] = {
        s: ({"model_file": args.model} if s in wanted else {"enabled": False}) for s in STAGES
    }
    if "hysteresis_inverse" not in wanted and "static_gain_m_per_v" in model:
        # bypassed: V = y / k_static with the model's gain, not the schema's default
        overrides["hysteresis_inverse"]["static_gain_m_per_v"] = model["static_gain_m_per_v"]
    overrides["*"] = {"sample_rate_hz": float(ref.sample_rate_hz)}
    config = args.config or "default"
    run = resolve_run(config, None, overrides)
    warning = rest_warning(ref.reference)
    if warning:
        print(warning, file=sys.stderr)
    signals = open_loop_chain(run, ref.reference)
    voltage = signals["drive_voltage"]
    driver = run["actuator_driver"]
    notes = [f"model: {args.model}", f"stages: {','.join(wanted) or 'none'}", f"config: {config}"]
    write_drive_csv(
        args.out,
        ref.time,
        ref.reference,
        voltage,
        sample_rate_hz=ref.sample_rate_hz,
        comments=notes,
    )
    print(
        f"{args.out}: {voltage.size} samples, {voltage.min():.3f} .. {voltage.max():.3f} V "
        f"(stages: {', '.join(wanted) or 'none, V = y / static_gain'}; driver of {config}, "
        f"soft start {driver['soft_start_s']:g} s)"
    )
    lo, hi = float(driver["limits.v_min"]), float(driver["limits.v_max"])
    warning = excess_warning(signals["voltage_command"], lo, hi, float(ref.sample_rate_hz))
    if warning:
        print(warning, file=sys.stderr)
    report_saturation(voltage, driver)
    return 0
