"""Reference-anchored nominal: a static-map correction shared by the reference records.

``diagnose`` gets ``references``: effect-free records of the same actuator that the
model was not fitted to.  The nominal model's error on a new signal is mostly its
static map (a PI identified on slow triangles, applied to a hysteresis of another
family).  That error is a property of the actuator, not of the record, so a correction
fitted on the references transfers to the measured run, provided its columns are the
same functions of the drive on every record:

    y_anchor = S_b[ (P + dP_a)[v] + c ],   S_b[s] = s + sum_j b_j d_{h_j}(s),

with P the model's PI part, dP_a play operators P_r (docs/models.md s.2) at thresholds
r = ANCHOR_PLAYS x the references' drive range (V, initial state 0 V: the actuator at
rest), c an offset (m), and d_h one-sided dead zones (Kuhnen 2003) of the PI output at
h = ANCHOR_DEAD_ZONES of its range over the references (m).  The weights (a, b, c)
solve the linearised problem (the columns are the sensitivities at a = b = c = 0,
through the rest of the nominal chain):

    min_theta  sum_i ||A_i theta - r_i||^2 / (n_i stroke_i^2) + lambda ||D theta||^2,

r_i = y_i - nominal_i the nominal residual of reference i over its valid samples, D the
columns' RMS (so lambda is dimensionless), i.e. ridge regression (Hoerl & Kennard 1970)
with each record counted once.  lambda is chosen from ``RIDGE_GRID`` by
leave-one-reference-out (with one reference: its training blocks against its held-out
blocks); lambda = inf (no correction) is on the grid, so the anchor is used only if it
lowers the out-of-sample error.  The model's own error is then the
leave-one-reference-out error of the anchored predictor.

The correction is the prediction's reference for the search (``diagnose``'s ``anchor``
option, off by default); it is not written to the model (``diagnose`` writes the named
effects into the nominal model).  Measured on the foreign plants (the study
``diagnosis_matrix --anchor``): the held-out error falls on smooth Preisach plants,
hardly on Duhem ones, and the hit rates were not better.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis import static_model
from piezo_openloop.core.hysteresis.play import play_operator_matrix
from piezo_openloop.diagnose.predictor import ModelPredictor

# play thresholds, fractions of the references' drive range: narrow plays draw the
# branch shape just after a reversal, wide ones the loop's width; 0 is a gain
ANCHOR_PLAYS = (0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7)
# dead zones of the PI output at these fractions of its range (loading-curve bend)
ANCHOR_DEAD_ZONES = (0.2, 0.4, 0.6, 0.8)
# ridge weights tried (dimensionless, see the module docstring); inf = no correction
RIDGE_GRID = (*np.logspace(-7, 1, 17).tolist(), float("inf"))


@dataclass(frozen=True)
class AnchorRecord:
    """One reference: drive v (V), measured y (m), and the samples a fit/score may use
    (``fit``) and the held-out samples (``hold``) of its own validation split."""

    v: np.ndarray
    y: np.ndarray
    valid: np.ndarray
    fit: np.ndarray
    hold: np.ndarray
    sample_period: float


@dataclass(frozen=True)
class Anchor:
    """A fitted static-map correction: thresholds (V), dead-zone levels (m), weights
    (offset m, play weights m/V, dead-zone slopes), and how it was chosen."""

    plays_v: tuple[float, ...]
    dead_zones_m: tuple[float, ...]
    offset_m: float
    play_weights: tuple[float, ...]
    dead_zone_weights: tuple[float, ...]
    ridge: float
    folds: str  # "references" (leave one out) or "blocks" (one reference)
    nominal_fraction: tuple[float, ...]  # per fold: nominal RMS / stroke, held out
    anchored_fraction: tuple[float, ...]  # per fold: anchored RMS / stroke, held out

    @property
    def is_zero(self) -> bool:
        return not np.isfinite(self.ridge)

    def summary(self) -> dict[str, Any]:
        """JSON-safe summary (the report's ``model_error.anchor``)."""
        return {
            "ridge": float(self.ridge) if np.isfinite(self.ridge) else "inf",
            "folds": self.folds,
            "used": not self.is_zero,
            "play_thresholds_v": [float(r) for r in self.plays_v],
            "dead_zone_levels_m": [float(h) for h in self.dead_zones_m],
            "nominal_rms_fraction": [float(x) for x in self.nominal_fraction],
            "anchored_rms_fraction": [float(x) for x in self.anchored_fraction],
        }


def _pi_part(model: Mapping[str, Any]) -> dict[str, Any] | None:
    """The model's hysteresis if it is a plain PI (the only type anchored), else None."""
    h = model.get("hysteresis")
    return dict(h) if isinstance(h, Mapping) and h.get("type") == "pi" else None


def anchorable(model: Mapping[str, Any]) -> bool:
    """Whether ``model`` can carry the correction (its hysteresis is a plain PI)."""
    return _pi_part(model) is not None


def column_levels(
    model: Mapping[str, Any], records: Sequence[AnchorRecord]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Play thresholds (V) and dead-zone levels (m) from the references' ranges: the same
    absolute columns on every record."""
    v_lo = min(0.0, min(float(np.min(r.v[r.valid])) for r in records))
    v_hi = max(float(np.max(r.v[r.valid])) for r in records)
    plays = tuple(float(f * (v_hi - v_lo)) for f in ANCHOR_PLAYS)
    pi = static_model({"hysteresis": _pi_part(model)})
    s = np.concatenate([np.asarray(pi.process(r.v))[r.valid] for r in records])
    s_lo, s_hi = float(np.min(s)), float(np.max(s))
    levels = [s_lo + f * (s_hi - s_lo) for f in ANCHOR_DEAD_ZONES]
    return plays, tuple(float(h) for h in levels if h > 0)


def design(
    model: Mapping[str, Any], v: np.ndarray, sample_period: float, plays, dead_zones
) -> tuple[np.ndarray, np.ndarray]:
    """(nominal prediction n, columns n x k) of one record: the sensitivities of the
    prediction to the offset, the play weights and the dead-zone weights at zero (m per
    unit weight), each through the nominal creep and mode stages."""
    pred = ModelPredictor(model, sample_period)
    s = pred.static(v)
    phis = [np.ones_like(v)]
    phis += list(play_operator_matrix(v, list(plays), 0.0))
    phis += [np.maximum(s - h, 0.0) for h in dead_zones]

    def tail(x: np.ndarray) -> np.ndarray:
        return pred.dynamics(pred.creep(x))

    zero = tail(np.zeros_like(v))
    cols = np.column_stack([tail(phi) - zero for phi in phis])
    return tail(s), cols


def _parts(model, records, plays, dead_zones) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per record, over its valid samples: (columns, nominal residual), both divided by
    the record's stroke (so every record counts in fractions of its own stroke)."""
    out = []
    for r in records:
        y0, a = design(model, r.v, r.sample_period, plays, dead_zones)
        stroke = max(float(np.ptp(r.y[r.valid])), 1e-30)
        out.append((a / stroke, (r.y - y0) / stroke))
    return out


def _theta(parts, masks, scale: np.ndarray, ridge: float) -> np.ndarray:
    """Ridge weights on the masked samples of each part, every record weighted by one
    over its sample count; columns divided by ``scale`` (ridge dimensionless)."""
    k = scale.size
    if not np.isfinite(ridge):
        return np.zeros(k)
    g = ridge * np.eye(k)
    b = np.zeros(k)
    for (a, e), m in zip(parts, masks, strict=True):
        if not m.any():
            continue
        an = a[m] / scale
        g += an.T @ an / m.sum()
        b += an.T @ e[m] / m.sum()
    return np.linalg.solve(g, b) / scale


def _scale(parts, masks) -> np.ndarray:
    a = np.concatenate([p[0][m] for p, m in zip(parts, masks, strict=True)])
    s = np.sqrt(np.mean(a * a, axis=0))
    return np.where(s > 0, s, 1.0)


def _anchor(plays, dzs, theta, ridge, folds, nominal, anchored) -> Anchor:
    n_p = len(plays)
    return Anchor(
        plays_v=tuple(plays),
        dead_zones_m=tuple(dzs),
        offset_m=float(theta[0]),
        play_weights=tuple(float(x) for x in theta[1 : 1 + n_p]),
        dead_zone_weights=tuple(float(x) for x in theta[1 + n_p :]),
        ridge=float(ridge),
        folds=folds,
        nominal_fraction=tuple(float(x) for x in nominal),
        anchored_fraction=tuple(float(x) for x in anchored),
    )


def anchored_model(model: Mapping[str, Any], anchor: Anchor | None) -> dict[str, Any]:
    """The model tree with the correction: a ``modified_pi`` of P + dP with offset
    c and S_b (module docstring); the model itself when ``anchor`` is None or zero, or
    when the corrected dead-zone map is not monotone (then plays and offset only)."""
    if anchor is None or anchor.is_zero or not anchorable(model):
        return dict(model)
    from piezo_openloop.diagnose.effects import _pi_plus

    pi = _pi_part(model)
    pi = _pi_plus(pi, list(anchor.plays_v), list(anchor.play_weights), 0.0)
    pi["offset"] = float(pi.get("offset", 0.0)) + anchor.offset_m
    out = dict(model)
    if anchor.dead_zones_m:
        tree = {
            "type": "modified_pi",
            "pi": pi,
            "dead_zone": {
                "thresholds": [0.0, *anchor.dead_zones_m],
                "weights": [1.0, *anchor.dead_zone_weights],
            },
            "offset": 0.0,
        }
        try:
            static_model({"hysteresis": tree})
            out["hysteresis"] = tree
            return out
        except ValueError:
            pass
    out["hysteresis"] = pi
    return out


def fit_anchor(model: Mapping[str, Any], records: Sequence[AnchorRecord]) -> Anchor | None:
    """The correction fitted on all ``records``, its ridge chosen out of sample (module
    docstring); None when the model is not a plain PI or there is no reference."""
    if not records or not anchorable(model):
        return None
    plays, dzs = column_levels(model, records)
    parts = _parts(model, records, plays, dzs)
    valid = [r.valid for r in records]
    scale = _scale(parts, valid)
    # folds: (fit mask per record, the record scored, its scored mask)
    if len(records) >= 2:
        kind = "references"
        none = [np.zeros_like(m) for m in valid]
        folds = [([none[j] if j == i else valid[j] for j in range(len(records))], i, valid[i])
                 for i in range(len(records))]  # fmt: skip
    else:
        kind = "blocks"
        r0 = records[0]
        folds = [([r0.fit & r0.valid], 0, r0.hold & r0.valid)]

    def errors(ridge: float) -> list[float]:
        out = []
        for masks, i, scored in folds:
            a, e = parts[i]
            rest = (e - a @ _theta(parts, masks, scale, ridge))[scored]
            out.append(float(np.sqrt(np.mean(rest * rest))) if rest.size else 0.0)
        return out

    table = {ridge: errors(ridge) for ridge in RIDGE_GRID}
    best = min(RIDGE_GRID, key=lambda lam: float(np.mean(np.square(table[lam]))))
    theta = _theta(parts, valid, scale, best)
    return _anchor(plays, dzs, theta, best, kind, table[float("inf")], table[best])


def leave_one_out(
    model: Mapping[str, Any], records: Sequence[AnchorRecord], anchor: Anchor
) -> list[dict[str, Any]]:
    """For each reference i, the model anchored on the others (the anchor's columns and
    ridge): what the measured run is to the full anchor, reference i is to this one.
    With one reference, the anchor fitted on its training blocks."""
    if anchor.is_zero:
        return [dict(model) for _ in records]
    parts = _parts(model, records, anchor.plays_v, anchor.dead_zones_m)
    valid = [r.valid for r in records]
    scale = _scale(parts, valid)
    out = []
    for i, r in enumerate(records):
        if len(records) >= 2:
            masks = [np.zeros_like(m) if j == i else m for j, m in enumerate(valid)]
        else:
            masks = [r.fit & r.valid]
        theta = _theta(parts, masks, scale, anchor.ridge)
        one = _anchor(anchor.plays_v, anchor.dead_zones_m, theta, anchor.ridge, anchor.folds,
                      anchor.nominal_fraction, anchor.anchored_fraction)  # fmt: skip
        out.append(anchored_model(model, one))
    return out
