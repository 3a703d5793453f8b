"""Offline identification of the compensator models from measured runs (no ROS import).

docs/models.md s.1: each compensator is designed for the system to its right, so the parts
are fitted in chain order from the actuator outwards:

1. hysteresis (s.2): a PI (or modified PI) model voltage (V) -> displacement (m) from
   slow periodic runs with reversals (0.1 Hz triangles of 30/60/90 V in the bimorph
   paper); the operator count is selected as in the bimorph paper's Fig. 6.
2. creep (s.3): from a long step hold, expressed for (hysteresis inverse + actuator):
   input = the displacement the static model predicts for the applied voltage (the PI
   model output), output = the measured displacement, so the model's static gain is
   about 1 m/m.  Linear form: y = (a + Gcr) u (cantilever paper); log form:
   d0 (1 + lam log10(t/t0)) (bimorph paper), written as a streaming log kernel.
3. dynamics (s.4): a second-order fit of a fast step response, whose input is the
   displacement predicted by the static and creep models, so that only the lightly
   damped mode remains; the input shaper is designed for its wn, zeta.

Without a hysteresis part the static model is the straight line of slope
``static_gain_m_per_v`` (what the bypassed hysteresis stage inverts).

The result's ``params`` is a nested dict for a ROS 2 params file: ``hysteresis`` (the
forward model, :func:`~piezo_openloop.core.hysteresis.hysteresis_from_params`), ``creep``
(the creep model with its ``type``: ``kelvin_voigt`` or ``log_kernel``), ``shaper``
(``type``, ``wn`` rad/s, ``zeta``: :func:`~piezo_openloop.core.shaping.shaper_from_params`)
and ``static_gain_m_per_v``.  Parts not asked for are absent.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from piezo_openloop.identify.checks import (
    PARTS,
    IdentificationError,
    check_hysteresis_run,
    check_signals,
    classify_run,
    run_name,
)
from piezo_openloop.identify.creep_part import (  # noqa: F401  (re-exported)
    CREEP_FIT_RATE_HZ,
    CREEP_T0_S,
    _fit_creep_part,
    identify_creep,
    identify_creep_form,
    identify_log_creep_controller,
)
from piezo_openloop.identify.dynamics_part import (
    _step_static_gain,
    identify_dynamics,
)
from piezo_openloop.identify.hysteresis_part import (  # noqa: F401  (re-exported)
    CONTINUITY_SAMPLES,
    _virgin_curve,
    hysteresis_records,
    identify_hysteresis,
    linear_static_gain,
)
from piezo_openloop.identify.joint_models import JOINT_ONLY
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.result import IdentifiedModel
from piezo_openloop.io.run_data import RunData

LabelledRun = tuple[str | None, RunData]

_NEEDS = {
    "hysteresis": "a slow (about 0.1 Hz) triangle or sine of the voltage with reversals",
    "creep": "one voltage step held for at least min_hold_s",
    "dynamics": "one fast voltage step sampled at 1 kHz or more",
}


# ---------------------------------------------------------------------------- assignment
def assign_runs(
    runs: Sequence[LabelledRun], parts: Sequence[str], min_hold_s: float
) -> tuple[dict[str, list[tuple[str, RunData]]], list[str]]:
    """Which runs inform which requested part; returns ({part: [(name, run)]}, notes).

    Labelled runs go to their part only; unlabelled ones to every requested part
    :func:`~piezo_openloop.identify.checks.classify_run` says they inform.
    """
    out: dict[str, list[tuple[str, RunData]]] = {p: [] for p in parts}
    notes: list[str] = []
    for i, item in enumerate(runs):
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], RunData)):
            raise ValueError(f"runs[{i}]: expected a (part label or None, RunData) pair")
        label, run = item
        name = run_name(run, i)
        check_signals(run, name)
        if label is not None:
            if label not in PARTS:
                raise IdentificationError(
                    f"{name}: unknown part label {label!r} (one of {', '.join(PARTS)})"
                )
            if label in out:
                out[label].append((name, run))
            else:
                notes.append(f"{name} labelled {label}, which was not asked for: not used")
            continue
        informs = classify_run(run, name, min_hold_s)
        if not informs:
            raise IdentificationError(
                f"{name}: cannot tell what this run informs (neither a slow periodic "
                "voltage with reversals nor a single held step); label it PART=RUN"
            )
        used = [p for p in informs if p in out]
        for p in used:
            out[p].append((name, run))
        if not used:
            notes.append(f"{name} informs {', '.join(informs)}, not asked for: not used")
    for p in parts:
        if not out[p]:
            raise IdentificationError(
                f"no run for {p}: need {_NEEDS[p]} (label it {p}=RUN if it was given)"
            )
    return out, notes


# ---------------------------------------------------------------------------- entry
def identify_model(
    runs: Sequence[LabelledRun],
    parts: Iterable[str] = PARTS,
    options: IdentifyOptions | Mapping[str, Any] | None = None,
    progress: Any = None,
) -> IdentifiedModel:
    """Identify the requested compensator models from measured runs (docs/models.md s.1-s.4).

    ``runs``: (part label or None, RunData) pairs; a label (hysteresis, creep, dynamics)
    says what the run is for, an unlabelled run is used for every requested part it can
    inform (rules: :mod:`piezo_openloop.identify.checks`).  ``parts``: which models to
    fit; the others are left out of the result.  ``options``: :class:`IdentifyOptions`
    or a mapping of its fields.  ``progress``: optional callable(str), told each stage
    with the elapsed time (s) as it starts.

    Raises ``IdentificationError`` naming the run and what is missing when the data
    cannot give a requested part; ``ValueError`` for bad arguments.
    """
    opts = IdentifyOptions.from_any(options)
    wanted = [parts] if isinstance(parts, str) else list(parts)
    bad = [p for p in wanted if p not in PARTS]
    if bad or not wanted:
        raise ValueError(f"parts: must be a non-empty subset of {PARTS}, got {wanted!r}")
    ordered = [p for p in PARTS if p in wanted]
    if not runs:
        raise IdentificationError("no runs given: nothing to identify")
    assigned, notes = assign_runs(runs, ordered, opts.min_hold_s)
    started = time.monotonic()

    def stage(text: str) -> None:
        if progress is not None:
            progress(f"[{time.monotonic() - started:7.1f} s] {text}")

    params: dict[str, Any] = {}
    fits: dict[str, float] = {}
    details: dict[str, dict[str, Any]] = {}
    if "hysteresis" in assigned and (
        opts.hysteresis_model in JOINT_ONLY
        or (opts.hysteresis_model == "auto" and ("creep" in assigned or "dynamics" in assigned))
    ):
        # one forward model, identified as one (docs/models.md s.1); hysteresis records
        # alone have nothing to leak into, and keep the held-out selection below; a class
        # only the joint fit has (JOINT_ONLY) takes this path whatever the records
        from piezo_openloop.identify.joint_workflow import identify_joint

        params, fits, details = identify_joint(assigned, opts, stage)
        if notes:
            details["notes"] = {"items": notes}
        stage("done")
        return IdentifiedModel(params=params, fits=fits, details=details)
    if "hysteresis" in assigned:
        stage(f"hysteresis ({opts.hysteresis_model}) from {len(assigned['hysteresis'])} run(s)")
        # with creep to come, "auto" selects on the creep-compensated runs (_fit_creep_part)
        first = (
            replace(opts, hysteresis_model="pi")
            if opts.hysteresis_model == "auto" and "creep" in assigned
            else opts
        )
        params["hysteresis"], fits["hysteresis"], details["hysteresis"] = identify_hysteresis(
            assigned["hysteresis"], first, progress=stage
        )
        xs = [check_hysteresis_run(r, n)[1:] for n, r in assigned["hysteresis"]]
        params["static_gain_m_per_v"] = linear_static_gain(
            np.concatenate([a for a, _ in xs]), np.concatenate([b for _, b in xs])
        )
    else:
        part = "creep" if "creep" in assigned else "dynamics"
        params["static_gain_m_per_v"] = _step_static_gain(assigned[part], part)
    if not params["static_gain_m_per_v"] > 0:
        raise IdentificationError(
            f"static gain {params['static_gain_m_per_v']:.4g} m/V is not positive: "
            "check the sign of the displacement signal"
        )
    if "creep" in assigned:
        stage("creep (and hysteresis refinement passes)")
        _fit_creep_part(assigned, params, fits, details, opts)
    if "dynamics" in assigned:
        stage("dynamics")
        params["shaper"], fits["dynamics"], details["dynamics"] = identify_dynamics(
            assigned["dynamics"], params, opts
        )
    if notes:
        details["notes"] = {"items": notes}
    stage("done")
    return IdentifiedModel(params=params, fits=fits, details=details)


__all__ = [
    "IdentifiedModel",
    "IdentifyOptions",
    "assign_runs",
    "identify_creep",
    "identify_dynamics",
    "identify_hysteresis",
    "identify_log_creep_controller",
    "identify_model",
    "linear_static_gain",
]
