"""``shaper: auto``: the shaper chosen by the error it predicts (issue 23; no ROS import).

docs/models.md s.1 "Shaper by predicted error".  Each candidate shaper S (none, ZV, ZVD,
each with the second mode's factor when the linear part has one worth shaping; with
``invert_lag`` also each with the amplifier lag inverted, ``lag_s``) is run in front of
the identified linear part L (dead time, lag, modes: what the chain leaves once the
hysteresis inverse and the creep compensator have done their work) on two kinds of reference:

- the plan's periodic records (the hysteresis records' measured displacement from its
  first sample, the references a user tracks): the largest |L[S[r]] - r| after the first
  ``SKIP_S``, in % of the record's stroke, the error the shaper's and L's delay cost;
- a unit step: the largest |L[S[step]] - 1| (%) from the later of the end of the shaper's
  span plus ``SETTLE_S`` and the first sample within ``REACHED`` of 1 (the overshoot
  and the ringing left, not the rise);

each with every mode of L detuned by -+``detune`` (relative; the mode's relative 1-sigma
times ``SIGMA_MULTIPLE``, at least ``MIN_DETUNE``): the worst of the three.  The score is
the larger of the periodic error over ``PERIODIC_TARGET_PCT`` and the step error over
``STEP_TARGET_PCT`` (issue 23's targets, so that neither kind of reference is given up for
the other); the candidate with the lowest score is chosen.  Units: s, rad/s, m/m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from piezo_openloop.core.shaping import streaming_shaper
from piezo_openloop.identify.linear_fit import LinearDynamics

SKIP_S = 0.02  # the first 20 ms of a periodic reference are not scored (as the benchmark)
SETTLE_S = 0.002  # after the shaper's span, the ringing is scored from here on (s)
STEP_S = 0.3  # the unit step's simulated length (s)
REACHED = 1e-3  # the step has risen once its response is within this of 1
SIGMA_MULTIPLE = 2.0
MIN_DETUNE = 0.01
PERIODIC_TARGET_PCT = 1.0
STEP_TARGET_PCT = 2.0
TYPES = ("none", "zv", "zvd")


def candidates(first: dict[str, float], second: dict[str, float], lag_s: float) -> list[dict]:
    """The candidate shaper params: TYPES x (with the second mode when ``second`` is
    given) x (with the lag inverse ``lag_s`` when > 0)."""
    out = []
    for kind in TYPES:
        seconds = [{}] if kind == "none" or not second else [{}, second]
        for sec in seconds:
            for lag in (0.0, float(lag_s)) if lag_s > 0 else (0.0,):
                sh: dict[str, Any] = {"type": kind, **first, **sec}
                if lag > 0:
                    sh["lag_s"] = lag
                out.append(sh)
    return out


def _detuned(dyn: LinearDynamics, factor: float) -> LinearDynamics:
    return replace(dyn, modes=tuple((w * factor, z) for w, z in dyn.modes), sigmas={}, info={})


def predicted_errors(
    shaper: dict[str, Any],
    dyn: LinearDynamics,
    refs: Sequence[np.ndarray],
    detune: float,
) -> dict[str, float]:
    """{"periodic_pct", "step_pct"} of ``shaper`` in front of ``dyn`` (module docstring),
    the worst over the detuned modes; ``refs`` periodic references (m) at dyn's rate."""
    ts = dyn.sample_period
    sh = streaming_shaper(shaper, ts)
    shaped = [sh.process(r - r[0]) for r in refs]
    sh.reset()
    n = max(8, round(STEP_S / ts))
    step = sh.process(np.concatenate([[0.0], np.ones(n - 1)]))
    settle = min(n - 2, round(sh.duration / ts + SETTLE_S / ts) + dyn.delay + 1)
    skip = round(SKIP_S / ts)
    periodic, ringing = 0.0, 0.0
    for f in (1.0 - detune, 1.0, 1.0 + detune):
        d = _detuned(dyn, f)
        for r, x in zip(refs, shaped, strict=True):
            y = d.apply(x[None, :])[0]
            e = np.abs(y - (r - r[0]))[skip:]
            periodic = max(periodic, 100.0 * float(e.max()) / (float(np.ptp(r)) or 1.0))
        y = d.apply(step[None, :])[0]
        reached = np.flatnonzero(y >= 1.0 - REACHED)
        k = max(settle, int(reached[0]) if reached.size else n - 1)
        ringing = max(ringing, 100.0 * float(np.max(np.abs(y[k:] - 1.0))))
    return {"periodic_pct": periodic, "step_pct": ringing}


def choose_shaper(
    dyn: LinearDynamics,
    first: dict[str, float],
    second: dict[str, float],
    refs: Sequence[np.ndarray],
    invert_lag: bool = False,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(the chosen shaper params, the table of every candidate with its predicted errors
    and score) for the linear part ``dyn`` (module docstring); ``invert_lag``: also the
    candidates with the lag inverted (off by default: the lead's jump at a step, clipped
    at the driver's and the amplifier's rails, costs more than it gains, and L's one pole
    holds the sensor's lag too, which the actuator does not have; docs/models.md s.4
    "Lag inversion")."""
    lag_s = -dyn.sample_period / math.log(dyn.pole) if dyn.pole > 0 and invert_lag else 0.0
    rel = float(dyn.sigmas.get("rel_wn", 0.0)) if dyn.sigmas else 0.0
    detune = max(MIN_DETUNE, SIGMA_MULTIPLE * rel)
    rows = []
    for sh in candidates(first, second, lag_s):
        err = predicted_errors(sh, dyn, refs, detune)
        score = max(err["periodic_pct"] / PERIODIC_TARGET_PCT, err["step_pct"] / STEP_TARGET_PCT)
        rows.append({"shaper": sh, **err, "score": score})
    best = min(rows, key=lambda r: r["score"])
    return dict(best["shaper"]), rows


__all__ = ["candidates", "choose_shaper", "predicted_errors"]
