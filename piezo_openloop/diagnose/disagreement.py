"""What the named effects leave (issue 28): disagreement never hidden, a rerun, an action.

- :func:`flag_windows`: a window (of the report's ``n_windows`` equal windows) whose
  residual RMS is at least ``DISAGREEMENT_MULTIPLE`` x the median of the other windows,
  before or after the named effects, is explained by a named effect (one whose ``where``
  overlaps it and after which the window is below that multiple) or reported as
  "unexplained disagreement at t1-t2 s, N times the rest" (N after the effects);
- :func:`rerun`: the held-out residual of the model as written (``model_out``: what a
  rerun with the augmented model predicts) against the nominal model's; whether it is
  halved (``HALVED``), and if not, why;
- :func:`action`: what to do about a named effect: rerun with the augmented model (the
  stage that reads it), or, when no stage compensates it, the effect's ``action``
  (what to record or measure, or which model class to identify).

Arrays in SI units (s, m); numpy only.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.diagnose.effects import CATALOGUE
from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.residual import rms, window_edges

DISAGREEMENT_MULTIPLE = 3.0  # a window this many x the median of the others is flagged
HALVED = 0.5  # the rerun's held-out RMS at most this fraction of the nominal model's
NOISE_MULTIPLE = 1.5  # a held-out RMS within this many noise floors is the noise


def _overlaps(a0: float, a1: float, windows: Sequence[Mapping[str, float]]) -> bool:
    return any(float(w["t_start"]) <= a1 and float(w["t_end"]) >= a0 for w in windows)


def flag_windows(
    t: np.ndarray,
    y: np.ndarray,
    y_before: np.ndarray,
    y_after: np.ndarray,
    valid: np.ndarray,
    count: int,
    effects: Sequence[Mapping[str, Any]],
) -> list[dict[str, Any]]:
    """The flagged windows (module docstring), each {"t_start", "t_end" (s),
    "rms_before_m", "rms_after_m", "times_the_rest_before", "times_the_rest" (after the
    effects), "explained_by" (effect name or None), "text"}."""
    edges = window_edges(t.size, count)
    rows = []
    for a, b in itertools.pairwise(edges):
        sel = np.zeros(t.size, dtype=bool)
        sel[a:b] = True
        sel &= valid
        if sel.sum() < 2:
            continue
        rows.append((a, b, rms(y - y_before, sel), rms(y - y_after, sel)))
    out: list[dict[str, Any]] = []
    if len(rows) < 2:
        return out
    before = np.array([r[2] for r in rows])
    after = np.array([r[3] for r in rows])
    for i, (a, b, rb, ra) in enumerate(rows):
        mb = float(np.median(np.delete(before, i)))
        ma = float(np.median(np.delete(after, i)))
        nb = rb / mb if mb > 0 else 0.0
        na = ra / ma if ma > 0 else 0.0
        if max(nb, na) < DISAGREEMENT_MULTIPLE:
            continue
        t0, t1 = float(t[a]), float(t[b - 1])
        by = None
        if na < DISAGREEMENT_MULTIPLE:
            by = next((e["name"] for e in effects if _overlaps(t0, t1, e.get("where", []))), None)
        if by is not None:
            text = (
                f"disagreement at {t0:.3g}-{t1:.3g} s, {nb:.1f} times the rest, explained by {by}"
            )
        else:
            n = na if na >= DISAGREEMENT_MULTIPLE else nb
            text = f"unexplained disagreement at {t0:.3g}-{t1:.3g} s, {n:.1f} times the rest"
        out.append(
            {
                "t_start": t0,
                "t_end": t1,
                "rms_before_m": float(rb),
                "rms_after_m": float(ra),
                "times_the_rest_before": float(nb),
                "times_the_rest": float(na),
                "explained_by": by,
                "text": text,
            }
        )
    return out


def rerun(
    model_out: Mapping[str, Any],
    v: np.ndarray,
    y: np.ndarray,
    y_before: np.ndarray,
    y_after: np.ndarray,
    hold: np.ndarray,
    sample_period: float,
    effects: Sequence[Mapping[str, Any]],
    noise_floor_m: float,
) -> dict[str, Any]:
    """The rerun with the augmented model as written (module docstring): {"holdout_rms_
    before_m", "holdout_rms_written_m", "holdout_rms_fitted_m", "ratio" (written over
    before), "halved", "why_not" ([] when halved or nothing is named)}."""
    before = rms(y - y_before, hold)
    fitted = rms(y - y_after, hold)
    try:
        written = rms(y - ModelPredictor(model_out, sample_period).predict(v), hold)
    except ValueError:  # the written model cannot run forward (reported, not raised)
        written = float("nan")
    ratio = written / before if before > 0 else float("nan")
    halved = bool(np.isfinite(ratio) and ratio <= HALVED)
    why: list[str] = []
    if effects and not halved:
        for e in effects:
            if str(e["compensated_by"]).startswith("not compensable"):
                why.append(f"{e['name']} is {e['compensated_by']}: the rerun cannot use it")
        floor = NOISE_MULTIPLE * noise_floor_m
        if fitted <= floor or written <= floor:
            why.append(
                f"the held-out residual is at the sensor noise ({fitted:.3g} m <= "
                f"{NOISE_MULTIPLE} x the noise floor {noise_floor_m:.3g} m)"
            )
        elif before > 0 and fitted / before > HALVED:
            why.append(
                f"the named effects remove {1 - (fitted / before) ** 2:.0%} of the held-out "
                f"residual power; the rest ({fitted:.3g} m RMS) is not theirs (the model's "
                "own error or an effect not in the catalogue)"
            )
        if np.isfinite(written) and written > 1.1 * fitted:
            why.append(
                f"the model as written ({written:.3g} m) leaves more than the fitted "
                f"augmentation ({fitted:.3g} m): part of the fit has no place in the model "
                "file (a mode's latency, a per-event size, a refit within the model's error)"
            )
        if not why:
            why.append("the rerun leaves more than half of the held-out residual")
    return {
        "holdout_rms_before_m": float(before),
        "holdout_rms_written_m": float(written),
        "holdout_rms_fitted_m": float(fitted),
        "ratio": float(ratio),
        "halved": halved,
        "why_not": why,
    }


def action(name: str, compensated_by: str) -> str:
    """What to do about effect ``name`` (module docstring)."""
    if not compensated_by.startswith("not compensable"):
        return (
            f"rerun with the augmented model (--out-model) as the model_file of "
            f"{compensated_by.split(' ')[0]}"
        )
    return CATALOGUE[name].action


__all__ = ["DISAGREEMENT_MULTIPLE", "HALVED", "action", "flag_windows", "rerun"]
