"""The gates a candidate passes to be named: evidence, the model's own error, size.

:func:`_evidence` (the signature test on what the best catch-all refit leaves),
:func:`_allow` (a catch-all against the model's own error on the reference records),
:func:`_gate` (practical significance: the noise floor, ``refine_tolerance``) and the
ranking of candidates on one effective sample size (:func:`_rank`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from piezo_openloop.diagnose.augmented import Candidate
from piezo_openloop.diagnose.effects import Record, signature
from piezo_openloop.diagnose.evidence import (
    CATCH_ALL,
    FLAT_RATIO,
    correlation_signature,
    saturation_signature,
)
from piezo_openloop.diagnose.options import DiagnoseOptions
from piezo_openloop.diagnose.predictor import ModelPredictor

# a catch-all refit is named only when it removes more than this many times the held-out
# RMS (as a fraction of stroke) that it also removes on the reference records: the
# model's own error varies from record to record (a factor 1.5 in RMS, 2.25 in power)
MODEL_ERROR_MULTIPLE = 1.5
# signatures tested beyond the static refit when the record has a nuisance basis
PROJECTED_SIGNATURES = {
    "rate_dependence": "lag against the input rate, beyond a static refit",
    "time_delay": "lag against the input rate, beyond a static refit",
    "thermal_drift": "correlation with the temperature term, beyond a static refit",
}
# effects named only with their signature (no "beats every catch-all" route): a clip is
# a change of the static map, which a catch-all's criterion cannot tell from one
SIGNATURE_REQUIRED = ("saturation",)


def _rank(tried: list[Candidate]) -> None:
    """criterion_rank of every fitted candidate (in place): the held-out criterion on one
    effective sample size, the best-fitting candidate's, so that candidates compare by
    held-out error and parameter count alone."""
    fitted = [c for c in tried if c.params is not None and np.isfinite(c.holdout_rms)]
    if not fitted:
        return
    n_ref = min(fitted, key=_ratio).n_eff_holdout
    for c in fitted:
        if c.holdout_rms_before > 0 and c.holdout_rms > 0:
            ratio = (c.holdout_rms / c.holdout_rms_before) ** 2
            c.criterion_rank = float(n_ref * np.log(ratio) + c.n_params * np.log(n_ref))


def _ratio(c: Candidate) -> float:
    """Held-out MSE after over before (each candidate on the residual it is judged on)."""
    if not c.holdout_rms_before > 0:
        return float("inf")
    return float((c.holdout_rms / c.holdout_rms_before) ** 2)


def _catch_all_prediction(tried: list[Candidate], y_cur: np.ndarray) -> np.ndarray:
    """The prediction of the best-fitting catch-all candidate (held-out RMS), else y_cur."""
    ca = [c for c in tried if c.name in CATCH_ALL and c.params is not None]
    ca = [c for c in ca if np.isfinite(c.holdout_rms) and c.holdout_rms < c.holdout_rms_before]
    return min(ca, key=lambda c: c.holdout_rms)._y if ca else y_cur  # type: ignore[attr-defined]


def _evidence(
    cand: Candidate,
    rec: Record,
    y_cur: np.ndarray,
    fs: float,
    y_catch: np.ndarray,
    catch_criterion: float,
    valid: np.ndarray,
) -> None:
    """The signature test of a candidate (in place), on the residual that the best
    catch-all refit leaves (``y_catch``): a signature counts only where a function of
    the input path cannot draw it.  A physical effect without its signature earns its
    place only if its held-out criterion beats every catch-all's (``catch_criterion``)."""
    if cand.params is None:
        return
    change = cand._y - y_cur  # type: ignore[attr-defined]
    if cand.name in PROJECTED_SIGNATURES and rec.nuisance is not None:
        # beyond the static refit: the residual and the signature's regressor both
        # projected off the nuisance basis, over the valid samples
        proj = dataclasses.replace(rec, local=False, project=True)
        x = change if cand.name == "thermal_drift" else -np.gradient(y_cur)
        cand.evidence = correlation_signature(
            PROJECTED_SIGNATURES[cand.name],
            proj.centred(rec.y - y_cur, valid),
            proj.centred(x, valid),
        )
    else:
        on_model = cand.name in CATCH_ALL or cand.name in SIGNATURE_REQUIRED
        r = rec.y - (y_cur if on_model else y_catch)
        cand.evidence = signature(
            cand.name, rec.t, rec.v, r, y_cur, change, rec.temperature, cand.params, fs
        )
    if cand.name == "saturation" and cand.evidence.get("present"):
        cand.evidence = {**cand.evidence, **_approach_flatness(rec.v, r, y_cur, cand.params)}
    specific = cand.name in ("creep", "vibration", "thermal_drift", "rate_dependence",
                             "time_delay")  # fmt: skip
    if cand.earns_place and cand.name in SIGNATURE_REQUIRED and not cand.evidence["present"]:
        cand.earns_place = False
        cand.note = f"no signature in the residual ({cand.evidence['test']})"
    if cand.earns_place and specific and not cand.evidence["present"]:
        if cand.criterion_rank < catch_criterion:
            cand.evidence["beats_catch_all"] = True  # no refit of the path does as well
        else:
            cand.earns_place = False
            cand.note = f"no signature in the residual ({cand.evidence['test']})"


def _approach_flatness(
    v: np.ndarray, r: np.ndarray, y_hat: np.ndarray, params: Mapping[str, Any]
) -> dict[str, Any]:
    """The saturation signature on the approach side only (evidence entries).

    A clip holds the actuator's input constant from the moment the drive crosses the
    limit, so the output is flat on the way to the drive's extremum as well as after it;
    a hysteresis of another family also flattens the output just after a reversal (its
    branch starts with the small reversible slope), which a clip then fits.  So each
    contiguous run beyond a fitted limit is cut at the drive's extremum within it and
    only its approach (the samples before the extremum: the drive still moving towards
    the limit's side) is tested (:func:`.evidence.saturation_signature`).  A run with no
    approach (a step beyond the limit) keeps the whole-run test.  Returns
    {"approach_ratio", "present"}.
    """
    lo, hi = float(np.min(params["_range"])), float(np.max(params["_range"]))
    ratios = []
    for key, side in (("v_max", 1.0), ("v_min", -1.0)):
        limit = float(params[key])
        if (side > 0 and not limit < hi) or (side < 0 and not limit > lo):
            continue
        beyond = side * (v - limit) >= 0
        keep = np.zeros_like(beyond)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], beyond.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            peak = a + int(np.argmax(side * v[a:b]))
            keep[a : (peak + 1 if peak - a >= 3 else b)] = True
        one = {**params, "v_min": lo, "v_max": hi, key: limit}
        v_cut = np.where(keep, v, limit - side * (hi - lo))  # outside: not beyond
        ratios.append(float(saturation_signature(v_cut, r, y_hat, one)["statistic"]))
    ratio = min(ratios, default=1.0)
    return {"approach_ratio": ratio, "present": bool(ratio <= FLAT_RATIO)}


def _allow(cand: Candidate, allowance: dict[str, Any] | None, stroke: float) -> None:
    """Catch-all gate against the model's own error (in place): a catch-all must remove
    more than ``MODEL_ERROR_MULTIPLE`` x the held-out RMS (fraction of stroke) it
    removes on the reference records; that test is its evidence.  (The time- and
    rate-dependent effects are judged beyond the static refit instead: their removal on
    the slow reference records says little about a faster measured run.)"""
    if allowance is None or cand.params is None:
        return
    limit = MODEL_ERROR_MULTIPLE * float(allowance["removed_fraction"].get(cand.name, 0.0))
    if cand.name not in CATCH_ALL:
        return
    own = float(allowance.get("holdout_rms_fraction", 0.0))
    before = cand.holdout_rms_before / stroke if stroke > 0 else 0.0
    cand.evidence = {
        "test": "removes more than on the reference records",
        "statistic": cand.removed_rms / stroke if stroke > 0 else 0.0,
        "z": 0.0,
        "present": bool(cand.removed_rms > limit * stroke and before > own),
        "limit_fraction_of_stroke": limit,
        "residual_fraction_of_stroke": before,
        "model_error_fraction_of_stroke": own,
    }
    if cand.earns_place and not cand.evidence["present"]:
        cand.earns_place = False
        cand.within_model_error = True
        cand.note = (
            f"within the model's own error: removes {cand.removed_rms:.3g} m held-out RMS "
            f"(the reference records allow {limit * stroke:.3g} m) of a residual "
            f"{before:.3g} x stroke (the references leave {own:.3g})"
        )


def _gate(
    cand: Candidate,
    name: str,
    predictor: ModelPredictor,
    tried: list[Candidate],
    opts: DiagnoseOptions,
    stroke: float,
    floor: float,
    references: bool = False,
) -> None:
    """Practical significance of a candidate that passed the criterion (in place).

    Every effect must remove at least ``noise_multiple`` x the sensor noise floor of
    held-out RMS (an effect the sensor cannot resolve sample by sample is not named).  A
    refinement of a part the model has must remove at least ``refine_tolerance`` x the
    stroke beyond what the one-parameter ``static_gain`` removes (the ``hysteresis``
    correction contains a gain, so a gain error alone is ``static_gain``).
    """
    if not cand.earns_place:
        return
    mse_b, mse_a = cand.holdout_rms_before**2, cand.holdout_rms**2
    removed = float(np.sqrt(max(mse_b - mse_a, 0.0)))
    if cand.local:  # judged on a shape (event units, static refit): its size is its contribution
        removed = max(removed, cand.size_rms)
    if removed < opts.noise_multiple * floor:
        cand.earns_place = False
        cand.note = f"removes {removed:.3g} m held-out RMS, below the noise floor {floor:.3g} m"
        return
    if references or not _refines(name, predictor):
        return  # with reference records, the model's own error is measured (_allow)
    simpler = [c for c in tried if c.name == "static_gain" and c.params is not None]
    if name != "static_gain" and simpler and np.isfinite(simpler[0].holdout_rms):
        mse_b = min(mse_b, simpler[0].holdout_rms ** 2)
    extra = float(np.sqrt(max(mse_b - mse_a, 0.0)))
    if extra < opts.refine_tolerance * stroke:
        cand.earns_place = False
        cand.note = (
            f"refinement of the model's {name}: removes {extra:.3g} m held-out RMS beyond "
            f"a gain, below refine_tolerance x stroke ({opts.refine_tolerance * stroke:.3g} m)"
        )


def _refines(name: str, predictor: ModelPredictor) -> bool:
    """Whether effect ``name`` re-fits a part the nominal model already has (the gain of
    an identified hysteresis model is such a part: its re-identification error, below
    ``refine_tolerance`` x stroke, is not a missing effect)."""
    part = {"hysteresis": "hysteresis", "static_gain": "hysteresis", "creep": "creep",
            "vibration": "shaper"}.get(name)  # fmt: skip
    return part is not None and part in predictor.params
