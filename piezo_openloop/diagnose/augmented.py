"""The augmented model, a candidate effect and its judgement on the held-out samples.

:class:`AugmentedModel` runs the stage chain (:data:`.effects.STAGES`) with the effects
added; :func:`_judge` computes a :class:`Candidate`'s information criterion (see
:mod:`.workflow`); :func:`static_refit_basis` is what a refit of the static model can
draw (the nuisance of the time- and rate-dependent effects).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.diagnose.effects import CATALOGUE, STAGES, Record
from piezo_openloop.diagnose.residual import correlation_time, window_edges
from piezo_openloop.io.run_data import RunData


@dataclass
class Candidate:
    """One effect tried at one iteration (criteria dimensionless, rms in m)."""

    name: str
    params: dict[str, Any] | None
    criterion_holdout: float = float("inf")
    criterion_train: float = float("inf")
    score: float = 0.0
    holdout_rms: float = float("nan")
    earns_place: bool = False
    note: str = ""
    n_params: int = 0
    n_eff_holdout: float = 2.0
    holdout_rms_before: float = float("nan")
    criterion_rank: float = float("inf")
    evidence: dict[str, Any] = field(default_factory=dict)
    within_model_error: bool = False
    local: bool = False  # judged within event units (effects.Record.centred)
    size_rms: float = 0.0  # held-out RMS of its contribution (m)

    @property
    def removed_rms(self) -> float:
        """Held-out RMS the candidate removes, sqrt(MSE_before - MSE_after) (m)."""
        return float(np.sqrt(max(self.holdout_rms_before**2 - self.holdout_rms**2, 0.0)))


class AugmentedModel:
    """The nominal model with the effects in ``effects`` ({name: params}) added."""

    def __init__(self, rec: Record, effects: Mapping[str, Mapping[str, Any]]) -> None:
        self.rec = rec
        self.effects = dict(effects)

    def stage(self, name: str, x: np.ndarray) -> np.ndarray:
        eff = CATALOGUE[name]
        if name in self.effects:
            return eff.apply(x, self.effects[name], self.rec)
        return eff.nominal(x, self.rec)

    def stage_inputs(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Input of every stage, and the prediction (m)."""
        x = self.rec.v
        inputs = {}
        for name in STAGES:
            inputs[name] = x
            x = self.stage(name, x)
        return inputs, x

    def predict(self) -> np.ndarray:
        return self.stage_inputs()[1]

    def tail(self, after: str):
        """Function: output of stage ``after`` -> prediction (the stages after it)."""
        rest = STAGES[STAGES.index(after) + 1 :]

        def run(x: np.ndarray) -> np.ndarray:
            for name in rest:
                x = self.stage(name, x)
            return x

        return run


def _fill(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NaNs linearly interpolated; returns (filled, finite mask)."""
    ok = np.isfinite(x)
    if ok.all():
        return x.astype(float), ok
    if not ok.any():
        return np.zeros_like(x, dtype=float), ok
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok]), ok


def block_masks(n: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, holdout) masks: contiguous blocks, the odd ones held out."""
    edges = window_edges(n, n_blocks)
    hold = np.zeros(n, dtype=bool)
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        if i % 2 == 1:
            hold[a:b] = True
    return ~hold, hold


def _criterion(r_before: np.ndarray, r_after: np.ndarray, mask: np.ndarray, tau: float, p: int):
    mb = float(np.mean(r_before[mask] ** 2))
    ma = float(np.mean(r_after[mask] ** 2))
    if mb == 0 or ma == 0:
        return (0.0 if ma >= mb else -np.inf), mb, ma
    n_eff = max(2.0, mask.sum() / tau)
    return n_eff * np.log(ma / mb) + p * np.log(n_eff), mb, ma


def _signals(run: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    if not isinstance(run, RunData):
        raise ValueError(f"run: expected a RunData, got {type(run).__name__}")
    v = run.voltage
    if v is None:
        raise ValueError("run: no drive_voltage or voltage_command signal")
    if run.displacement is None:
        raise ValueError("run: no displacement signal")
    if len(run) < 50:
        raise ValueError(f"run: {len(run)} samples are too few to diagnose (need >= 50)")
    if not run.sample_rate_hz > 0:
        raise ValueError("run: unknown sample rate")
    temp = run.temperature
    if temp is not None and not np.any(np.isfinite(temp)):
        temp = None
    if temp is not None:
        temp = _fill(temp)[0]
    return run.time, v, run.displacement, temp


def _judge(cand: Candidate, y, y_cur, y_new, train, hold, p, rec: Record | None = None) -> None:
    """Criteria of ``cand`` (in place); with a ``local`` record (:meth:`Record.centred`)
    on the residuals with each event unit's mean removed, per set."""
    r_b, r_a = y - y_cur, y - y_new
    valid = train | hold
    if rec is not None and (
        (rec.local and rec.units is not None) or (rec.project and rec.nuisance is not None)
    ):
        cb, ca = np.zeros_like(r_b), np.zeros_like(r_a)
        for m in (train, hold):
            cb[m], ca[m] = rec.centred(r_b, m), rec.centred(r_a, m)
        r_b, r_a = cb, ca
    tau = correlation_time(r_a[valid])
    cand.criterion_holdout, mb, ma = _criterion(r_b, r_a, hold, tau, p)
    cand.criterion_train, *_ = _criterion(r_b, r_a, train, tau, p)
    cand.score = float(1.0 - ma / mb) if mb > 0 else 0.0
    cand.holdout_rms = float(np.sqrt(ma))
    cand.holdout_rms_before = float(np.sqrt(mb))
    cand.n_params = int(p)
    cand.n_eff_holdout = max(2.0, hold.sum() / tau)
    cand.earns_place = bool(cand.criterion_holdout < 0 and cand.criterion_train < 0 and ma < mb)


# play thresholds of the static refit basis, fractions of the input's excursion: a narrow
# play draws the branch shape just after a reversal, a wide one the loop's width
STATIC_REFIT_PLAYS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7)
STATIC_REFIT_DEAD_ZONES = (0.25, 0.5, 0.75)  # dead zones at these fractions of the output


def static_refit_basis(rec: Record) -> np.ndarray:
    """What a refit of the nominal static (hysteresis) model can draw, n x k (m).

    The model's own error on a record it was not fitted to is, for a rate-independent
    static model, mostly its loop shape: the sensitivities of the prediction to a
    correction of that static map span it.  Columns, each through the rest of the
    nominal chain (creep, mode): an offset, a gain (the static output u), play
    operators P_r[x] of the static stage's input x at r = STATIC_REFIT_PLAYS of its
    excursion (r = 0 the input itself; docs/models.md s.2) and one-sided dead zones of u
    at STATIC_REFIT_DEAD_ZONES of its range (Kuhnen 2003).  The time- and
    rate-dependent effects (``beyond_static``) are fitted and judged on what is
    orthogonal to these columns (:meth:`.effects.Record.centred`).
    """
    from piezo_openloop.core.hysteresis.play import play_operator_matrix

    aug = AugmentedModel(rec, {})
    inputs, _ = aug.stage_inputs()
    x = inputs["hysteresis"]
    u = inputs["hysteresis_asymmetry"]
    tail = aug.tail("hysteresis")
    zero = tail(np.zeros_like(x))
    span = float(np.max(np.abs(x - x[0])))
    phis = [u]
    if span > 0:
        r = [span * f for f in STATIC_REFIT_PLAYS]
        phis += list(play_operator_matrix(x, r, float(x[0])))
    lo, width = float(np.min(u)), float(np.ptp(u))
    phis += [np.maximum(u - (lo + f * width), 0.0) for f in STATIC_REFIT_DEAD_ZONES]
    cols = [np.ones_like(x)] + [tail(phi) - zero for phi in phis]
    return np.column_stack(cols)


def _sel(x: np.ndarray | None, mask: np.ndarray) -> np.ndarray | None:
    return None if x is None else x[mask]


def _public(params: Mapping[str, Any]) -> dict[str, Any]:
    """Parameters without the fit's private entries (keys starting with '_')."""
    return {k: v for k, v in params.items() if not k.startswith("_")}
