"""What the named effects leave (issue 28): disagreement never hidden, a rerun, an action.

- :func:`flag_windows`: a window (of the report's ``n_windows`` equal windows) whose
  residual RMS is at least ``DISAGREEMENT_MULTIPLE`` x the median of the other windows,
  before or after the named effects, is explained by a named effect (one whose ``where``
  overlaps it and after which the window is below that multiple) or reported as
  "unexplained disagreement at t1-t2 s, N times the rest" (N after the effects);
- :func:`rerun`: the held-out residual of the model as written (``model_out``: what a
  rerun with the augmented model predicts) against the nominal model's, on the record
  and on the effects' part of it (:func:`effect_part`: the residual as the named
  effects were judged, within event units and beyond a refit of the static model, so
  that the model's own static error, a level per hold no named effect touches, is not
  counted against them); whether that part is halved (``HALVED``), and if not, why;
- :func:`action`: what to do about a named effect: rerun with the augmented model (the
  stage that reads it), or, when no stage compensates it, the effect's ``action``
  (what to record or measure, or which model class to identify).

Arrays in SI units (s, m); numpy only.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.diagnose.augmented import AugmentedModel
from piezo_openloop.diagnose.effects import CATALOGUE, DIAGNOSED_KEY, Record
from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.residual import rms, window_edges

DISAGREEMENT_MULTIPLE = 3.0  # a window this many x the median of the others is flagged
HALVED = 0.5  # the rerun's held-out RMS at most this fraction of the nominal model's
NOISE_MULTIPLE = 1.5  # a held-out RMS within this many noise floors is the noise
# the noise taken off the effects' part: the low end of the floor estimate, which read
# 0.96..1.20 x the true sensor noise (with its quantiser) on the foreign family
# (development seed 5), so that an overestimated floor does not flatter the ratio
NOISE_LOW = 0.8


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


def written_forward(
    rec: Record, model_out: Mapping[str, Any], effects: Sequence[Mapping[str, Any]]
) -> tuple[np.ndarray, np.ndarray]:
    """(the chain's prediction, the model file's prediction) of the model as written (m):
    the sections the chain's stages read (:class:`.predictor.ModelPredictor`), and those
    with every named effect written under ``diagnosed.<name>`` run by its catalogue
    stage from the written parameters (a temperature term needs the record's
    temperature: what the file predicts, though no stage of the chain reads it).
    Raises ValueError when the written model cannot run forward."""
    pred = ModelPredictor(model_out, rec.sample_period)
    chain = pred.predict(rec.v)
    written = (model_out.get(DIAGNOSED_KEY) or {}) if isinstance(model_out, Mapping) else {}
    extra = {
        str(e["name"]): dict(written[e["name"]])
        for e in effects
        if str(e.get("written_to", "")).startswith(DIAGNOSED_KEY + ".") and e["name"] in written
    }
    if not extra:
        return chain, chain
    try:
        whole = AugmentedModel(dataclasses.replace(rec, predictor=pred), extra).predict()
    except (KeyError, TypeError):  # a section the catalogue stage cannot run
        return chain, chain
    return chain, whole


def effect_part(rec: Record, names: Sequence[str]) -> Record:
    """``rec`` set to centre residuals as the named effects were judged
    (:meth:`.effects.Record.centred`): within event units when one of them is a local
    (time-dependent) effect, beyond the static refit when one is judged beyond it and
    the record has that basis (reference records given); as is for catch-alls."""
    local = any(CATALOGUE[n].local for n in names) and rec.units is not None
    project = any(CATALOGUE[n].beyond_static for n in names) and rec.nuisance is not None
    return dataclasses.replace(rec, local=bool(local), project=bool(project))


def rerun(
    model_out: Mapping[str, Any],
    rec: Record,
    y_before: np.ndarray,
    y_after: np.ndarray,
    hold: np.ndarray,
    effects: Sequence[Mapping[str, Any]],
    noise_floor_m: float,
) -> dict[str, Any]:
    """The rerun with the augmented model as written (module docstring): {"holdout_rms_
    before_m", "holdout_rms_written_m" (the chain's stages), "holdout_rms_fitted_m",
    "ratio" (written over before, on the record), "effect_ratio" (the model file's
    prediction over the nominal, on the effects' part, :func:`effect_part`, each RMS
    above the sensor noise: sqrt(RMS^2 - (NOISE_LOW floor)^2)),
    "effect_ratio_fitted", "halved" (effect_ratio <= HALVED), "why_not" ([] when halved
    or nothing is named)}."""
    y = rec.y
    before = rms(y - y_before, hold)
    fitted = rms(y - y_after, hold)
    try:
        chain, whole = written_forward(rec, model_out, effects)
        written = rms(y - chain, hold)
    except ValueError:  # the written model cannot run forward (reported, not raised)
        chain = whole = np.full_like(y, np.nan)
        written = float("nan")
    ratio = written / before if before > 0 else float("nan")
    part = effect_part(rec, [str(e["name"]) for e in effects])

    def part_rms(y_hat: np.ndarray) -> float:
        return float(np.sqrt(np.mean(part.centred(y - y_hat, hold) ** 2))) if hold.any() else 0.0

    noise = NOISE_LOW * noise_floor_m

    def above_noise(y_hat: np.ndarray) -> float:
        """RMS of the part above the sensor noise (m): no model explains the noise."""
        return float(np.sqrt(max(part_rms(y_hat) ** 2 - noise**2, 0.0)))

    part_before = above_noise(y_before)
    effect_ratio = above_noise(whole) / part_before if part_before > 0 else float("nan")
    effect_fitted = above_noise(y_after) / part_before if part_before > 0 else float("nan")
    halved = bool(np.isfinite(effect_ratio) and effect_ratio <= HALVED)
    why: list[str] = []
    # the model file predicts these, but no stage of the chain reads them
    chain_cannot = [
        f"{e['name']} is {e['compensated_by']}: the chain's rerun cannot use it"
        for e in effects
        if str(e["compensated_by"]).startswith("not compensable")
    ]
    if effects and not halved:
        why += chain_cannot
        floor = NOISE_MULTIPLE * noise_floor_m
        if not part_before > 0:
            why.append(
                f"the effects' part of the held-out residual is within the sensor noise "
                f"({part_rms(y_before):.3g} m RMS, noise floor {noise_floor_m:.3g} m)"
            )
        elif fitted <= floor or written <= floor:
            why.append(
                f"the held-out residual is at the sensor noise ({fitted:.3g} m <= "
                f"{NOISE_MULTIPLE} x the noise floor {noise_floor_m:.3g} m)"
            )
        elif np.isfinite(effect_fitted) and effect_fitted > HALVED:
            why.append(
                f"the named effects remove {1 - effect_fitted**2:.0%} of the held-out "
                f"residual power of their part; the rest ({fitted:.3g} m RMS on the record)"
                " is not theirs (the model's own error or an effect not in the catalogue)"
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
        "effect_ratio": float(effect_ratio),
        "effect_ratio_fitted": float(effect_fitted),
        "halved": halved,
        "why_not": why,
        "chain_cannot": chain_cannot,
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
