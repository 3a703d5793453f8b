"""Shaper variants on one foreign actuator of the identification benchmark (no ROS import).

One actuator (``--seed``, ``--case``: as :mod:`identification_benchmark` draws it) is
identified once with the CLI's defaults; its params are then scored
(:func:`identification_scoring.score`) with the shaper replaced by none, ZV or ZVD (the
identified modes; with the second mode's factor when the model has one), each without
and with the identified lag inverted (``shaper.lag_s`` = the identify details'
``dynamics.lag_time_constant_s``, docs/models.md s.4 "Lag inversion"), and, as the
variants ``...+lag_v``, with the same lag inverse applied after the hysteresis inverse
(in volts, before the driver) instead.  The peer is scored beside them.  Prints one row
per variant: the periodic max errors (% of stroke), overshoot (%), residual vibration
(um) and drift (um).

    python -m piezo_openloop.workflows.studies.shaper_variants --seed 1000 --case 0
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.shaping import SECOND_MODE_KEYS, lag_inverse_taps
from piezo_openloop.identify.peer import identify_peer
from piezo_openloop.workflows.studies import identification_scoring as scoring
from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator
from piezo_openloop.workflows.studies.identification_benchmark import (
    calibration_records,
    project_params,
)

SHORT = ("tri 2 Hz", "tri 0.25 Hz", "sine 5 Hz", "minor", "over %", "resid um", "drift um")


def _lead_after_inverse(lag_s: float):
    """A ``compensate`` that applies the lag inverse to the hysteresis inverse's output."""

    def compensate(act: ForeignActuator, params: dict[str, Any], ref: np.ndarray) -> np.ndarray:
        from piezo_openloop.graph.chain import BUILDERS, build_driver
        from piezo_openloop.graph.runconfig import resolve_run

        run = resolve_run("default", None, scoring._overrides(act, params))
        x = np.asarray(ref, dtype=float)
        for stage in ("input_shaper", "creep_compensator", "hysteresis_inverse"):
            x = BUILDERS[stage](run[stage]).process(x)
        lead = lag_inverse_taps(lag_s, 1.0 / act.fs)
        x = lead[0] * x + lead[1] * np.concatenate([x[:1], x[:-1]])
        return np.asarray(build_driver(run["actuator_driver"]).process(x))

    return compensate


def variants(seed: int, case: int) -> dict[str, dict[str, Any]]:
    """{variant: scores} for actuator ``case`` of ``seed`` (module docstring)."""
    act = ForeignActuator.random(np.random.default_rng([seed, case]), (1000.0, 10000.0))
    records = calibration_records(act, 1000 * seed + 10 * case)
    proj = project_params(records)
    if proj["params"] is None or "shaper" not in proj["params"]:
        raise SystemExit(f"shaper_variants: no shaper identified ({proj['error']})")
    params = proj["params"]
    lag = float(proj["details"]["dynamics"].get("lag_time_constant_s", 0.0))
    sc = 1000 * seed + 10 * case + 5
    out = {"peer": scoring.score(act, identify_peer(records), sc), "identified": {}}
    out["identified"] = scoring.score(act, params, sc)
    sh = params["shaper"]
    one = {k: v for k, v in sh.items() if k not in SECOND_MODE_KEYS}
    shapes = {"none": one, "zv": one, "zvd": one}
    if "wn2" in sh:
        shapes.update({"zv+2": sh, "zvd+2": sh})
    original = scoring.compensate
    try:
        for name, base in shapes.items():
            q = copy.deepcopy(params)
            q["shaper"] = {**base, "type": name.split("+")[0]}
            out[name] = scoring.score(act, q, sc)
            if lag > 0:
                q_lag = copy.deepcopy(q)
                q_lag["shaper"]["lag_s"] = lag
                out[name + "+lag"] = scoring.score(act, q_lag, sc)
                scoring.compensate = _lead_after_inverse(lag)
                out[name + "+lag_v"] = scoring.score(act, q, sc)
                scoring.compensate = original
    finally:
        scoring.compensate = original
    out["_about"] = {"actuator": act.describe(), "lag_s": lag}
    return out


def main(argv: Sequence[str] | None = None) -> None:  # pragma: no cover - the command
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--case", type=int, default=0)
    args = ap.parse_args(argv)
    res = variants(args.seed, args.case)
    about = res.pop("_about")
    print(f"{about['actuator']}; identified lag {1e3 * about['lag_s']:.3g} ms")
    print("| variant | " + " | ".join(SHORT) + " |")
    print("|---|" + "---|" * len(SHORT))
    for name, m in res.items():
        vals = " | ".join(f"{m[k]:.3g}" for k in scoring.METRICS)
        print(f"| {name} | {vals} |")


if __name__ == "__main__":  # pragma: no cover
    main()
