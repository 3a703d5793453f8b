"""Held-out selection of the hysteresis model class and size (no ROS import).

docs/models.md s.2 and s.6: the in-sample fit always improves with more parameters, so it
cannot choose between model classes or sizes.  Here every record is split in time: the
first ``1 - holdout_fraction`` of its samples fit each candidate, the model is then run
over the whole record from the record's start state and scored (fit %, docs/models.md s.6)
on the held-out tail only, which the fit never saw (the same sensor offset, so no
offset is re-estimated).  The chosen candidate is the one with the fewest parameters
whose held-out fit is within ``selection_tol_pct`` percentage points of the best; it is
then refitted on all samples.

Candidates (:func:`candidates`):

- ``pi``, ``modified_pi``, ``shaped_pi`` with n operators (thresholds by the option
  ``threshold_method``);
- ``bouc_wen``: one Duhem-class model (8 parameters,
  :mod:`piezo_openloop.identify.bouc_wen_fit`), for actuators whose loops drift from
  rest to a periodic loop and whose valleys depend on the peak before them, which no
  PI / Preisach model represents (return-point memory);
- ``rate_dependent_pi``: the same PI in series with a unit-gain lag G(z) = z^-d (1 - p) /
  (1 - p z^-1) (:func:`~piezo_openloop.identify.hysteresis_fit.lag_filter`), d in
  0..``max_delay_samples`` samples, p = exp(-1 / m) for a time constant of m in
  ``LAG_TIME_CONSTANTS_SAMPLES`` samples (p = 0 for m = 0): the rate dependence (phase
  lag) a loop shows when the record is not quasi-static.  Only for records of one
  sample rate (G is per sample);
- ``rate_dependent_modified_pi``: the same lags in front of Kuhnen's modified PI with
  ``n_dead_zones`` one-sided dead zones (:mod:`piezo_openloop.identify.rate_modified_fit`):
  a lagged loop whose rising and falling branches curve differently.

With ``auto`` the data first says which classes it can inform (:func:`data_evidence`):

- rate dependence: a rate-independent hysteresis (any PI, Preisach) turns when its
  input turns, so its output extremum falls on the input's; when the displacement
  extremum lags the voltage reversal by ``RATE_LAG_MIN_SAMPLES`` or more (median over
  the reversals), the record is not quasi-static and only the rate-dependent class can
  represent it (a static class with more freedom fits the lagged loop at the recorded
  rate only, and fails at other amplitudes);
- per-operator shapes (shaped_pi): identifiable only from loops of several amplitudes
  (reversal levels spread over ``SHAPE_MIN_LEVEL_SPREAD`` of the range); with loops of
  one amplitude every operator's output is a fixed function of the loop phase.

Units: x V, y m; ``sample_period`` s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis import partition_thresholds, uniform_thresholds
from piezo_openloop.core.metrics import fit_percent
from piezo_openloop.identify.bouc_wen_fit import fit_bouc_wen_records
from piezo_openloop.identify.hysteresis_fit import (
    fit_modified_pi_records,
    fit_pi_records,
    fit_rate_dependent_pi_records,
    fit_shaped_pi_records,
    simulate_records,
)
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.rate_modified_fit import fit_rate_dependent_modified_pi_records

Record = tuple[np.ndarray, np.ndarray]

OPERATOR_COUNTS = (2, 3, 4, 6, 8, 10, 12, 16, 20)  # sizes tried (capped at max_operators)
LAG_TIME_CONSTANTS_SAMPLES = (0, 1, 2, 4)  # lag time constants tried (samples; 0: none)
STATIC_CLASSES = ("pi", "modified_pi", "shaped_pi")
RATE_CLASSES = ("rate_dependent_pi", "rate_dependent_modified_pi")  # behind a lag G
MIN_TRAIN_SAMPLES = 20
RATE_LAG_MIN_SAMPLES = 1.0  # median reversal lag (samples) that shows rate dependence
SHAPE_MIN_LEVEL_SPREAD = 0.1  # spread of the reversal levels (share of the x range)
REVERSAL_SHARE = 0.05  # a reversal: x turns back by 5 % of its range


def reversals(x: np.ndarray) -> list[int]:
    """Indices of the voltage turning points: x turns back by ``REVERSAL_SHARE`` of its
    range from its running extreme (the index of that extreme)."""
    tol = REVERSAL_SHARE * float(np.ptp(x))
    if tol == 0:
        return []
    out: list[int] = []
    direction, k_hi, k_lo = 0, 0, 0
    for k in range(1, x.size):
        if x[k] > x[k_hi]:
            k_hi = k
        if x[k] < x[k_lo]:
            k_lo = k
        if direction >= 0 and x[k_hi] - x[k] >= tol:
            if direction > 0:
                out.append(k_hi)
            direction, k_lo = -1, k
        elif direction <= 0 and x[k] - x[k_lo] >= tol:
            if direction < 0:
                out.append(k_lo)
            direction, k_hi = 1, k
    return out


def data_evidence(records: Sequence[Record]) -> dict[str, Any]:
    """What the records show (module docstring): reversals, median reversal lag of the
    displacement (samples), spread of the reversal levels (share of the x range),
    ``rate_dependent`` and ``several_amplitudes``."""
    lags: list[int] = []
    levels: list[float] = []
    span = float(np.ptp(np.concatenate([x for x, _ in records])))
    for x, y in records:
        idx = reversals(x)
        for j, k in enumerate(idx):
            prev = idx[j - 1] if j else 0
            nxt = idx[j + 1] if j + 1 < len(idx) else x.size - 1
            lo, hi = k - (k - prev) // 2, k + (nxt - k) // 2 + 1
            up = x[k] >= x[prev] if j else x[k] >= x[0]
            seg = y[lo:hi]
            lags.append(lo + int(np.argmax(seg) if up else np.argmin(seg)) - k)
            levels.append(float(x[k]))
    lag = float(np.median(lags)) if len(lags) >= 3 else 0.0
    lv = np.array(levels)
    spread = 0.0
    if lv.size >= 3 and span > 0:
        mid = 0.5 * (lv.max() + lv.min())
        tops, bots = lv[lv >= mid], lv[lv < mid]
        spread = (
            max(
                float(np.ptp(tops)) if tops.size else 0.0, float(np.ptp(bots)) if bots.size else 0.0
            )
            / span
        )
    return {
        "reversals": len(lags),
        "reversal_lag_samples": lag,
        "reversal_level_spread": spread,
        "rate_dependent": lag >= RATE_LAG_MIN_SAMPLES,
        "several_amplitudes": spread >= SHAPE_MIN_LEVEL_SPREAD,
    }


@dataclass(frozen=True)
class Candidate:
    """One hysteresis model to try: class, operator count, lag delay (samples) and pole."""

    model: str
    n_operators: int
    delay: int = 0
    pole: float = 0.0

    def n_params(self, opts: IdentifyOptions) -> int:
        """Free parameters: weights + offset, plus dead zones, shape slopes or the lag."""
        n = self.n_operators
        if self.model == "shaped_pi":
            return n * (int(opts.shape_knots) - 1) + 1
        if self.model == "modified_pi":
            return n + 1 + 2 * int(opts.n_dead_zones)
        if self.model in RATE_CLASSES:
            lag = int(self.delay > 0) + int(self.pole > 0)
            dead = int(opts.n_dead_zones) if self.model == "rate_dependent_modified_pi" else 0
            return n + 1 + lag + dead
        if self.model == "bouc_wen":
            return 8  # b, g and the 6 output-map coefficients
        return n + 1

    def label(self) -> str:
        if self.model == "bouc_wen":
            return "bouc_wen"
        out = f"{self.model} n={self.n_operators}"
        if self.model in RATE_CLASSES:
            out += f" delay={self.delay} pole={self.pole:.3g}"
        return out


def candidates(
    opts: IdentifyOptions, one_rate: bool, evidence: dict[str, Any] | None = None
) -> list[Candidate]:
    """The candidates for ``opts.hysteresis_model`` and ``opts.n_operators`` (None: the
    sizes of ``OPERATOR_COUNTS`` up to max_operators).  ``auto``: the classes the
    ``evidence`` (:func:`data_evidence`) allows, every class without it."""
    sizes = (
        [int(opts.n_operators)]
        if opts.n_operators is not None
        else [n for n in OPERATOR_COUNTS if n <= int(opts.max_operators)] or [1]
    )
    wanted = opts.hysteresis_model
    classes = [*STATIC_CLASSES, *RATE_CLASSES] if wanted == "auto" else [wanted]
    if wanted == "auto" and evidence is not None:
        if evidence["rate_dependent"] and one_rate:
            # the plain PI stays a candidate (issue 23: never worse than the simple method
            # on held-out data); a lagged loop is what the rate-dependent classes are for
            classes = ["pi", *RATE_CLASSES]
        else:
            classes = [
                c for c in STATIC_CLASSES if c != "shaped_pi" or evidence["several_amplitudes"]
            ]
            classes.append("bouc_wen")  # rate independent too: not for a lagged loop
    elif wanted == "auto":
        classes.insert(len(STATIC_CLASSES), "bouc_wen")
    out: list[Candidate] = []
    for cls in classes:
        if cls == "bouc_wen":
            out.append(Candidate(cls, 1))
            continue
        if cls not in RATE_CLASSES:
            out += [Candidate(cls, n) for n in sizes]
            continue
        if not one_rate:
            continue
        for d in range(int(opts.max_delay_samples) + 1):
            for m in LAG_TIME_CONSTANTS_SAMPLES:
                pole = 0.0 if m == 0 else math.exp(-1.0 / m)
                if d == 0 and m == 0:
                    continue  # the static PI
                out += [Candidate(cls, n, d, pole) for n in sizes]
    return out


def thresholds_for(
    records: Sequence[Record],
    n: int,
    opts: IdentifyOptions,
    virgin: Record,
    rest: float | None,
) -> np.ndarray:
    """Thresholds (V) of ``n`` operators by ``opts.threshold_method`` (docs/models.md s.2)."""
    if opts.threshold_method == "partition":
        return partition_thresholds(virgin[0], virgin[1], n)
    reach = max(float(np.max(np.abs(x - (x[0] if rest is None else rest)))) for x, _ in records)
    return uniform_thresholds(reach, n)


def fit_candidate(
    cand: Candidate,
    records: Sequence[Record],
    opts: IdentifyOptions,
    virgin: Record,
    sample_period: float,
    rest: float | None = None,
    cache: dict | None = None,
) -> tuple[Any, float]:
    """Fit one candidate to ``records`` (each from its start state); (model, fit %).
    ``cache``: see :func:`~piezo_openloop.identify.hysteresis_fit.fit_rate_dependent_pi_records`."""
    if cand.model == "bouc_wen":
        return fit_bouc_wen_records(records, rest)
    r = thresholds_for(records, cand.n_operators, opts, virgin, rest)
    if cand.model == "modified_pi":
        return fit_modified_pi_records(records, r, n_dead_zones=opts.n_dead_zones, rest=rest)
    if cand.model == "shaped_pi":
        return fit_shaped_pi_records(records, r, n_knots=opts.shape_knots, rest=rest)
    if cand.model == "rate_dependent_pi":
        return fit_rate_dependent_pi_records(
            records, r, sample_period, cand.delay, cand.pole, rest=rest, cache=cache
        )
    if cand.model == "rate_dependent_modified_pi":
        n_dz = max(1, int(opts.n_dead_zones))
        return fit_rate_dependent_modified_pi_records(
            records, r, sample_period, cand.delay, cand.pole, n_dz, rest=rest, cache=cache
        )
    return fit_pi_records(records, r, rest=rest)


def split_records(records: Sequence[Record], fraction: float) -> list[int]:
    """Per record, the first held-out sample index: the last ``fraction`` is held out."""
    out = []
    for x, _ in records:
        cut = round((1.0 - fraction) * x.size)
        out.append(min(max(cut, MIN_TRAIN_SAMPLES), x.size - 1))
    return out


def held_out_fit(model: Any, records: Sequence[Record], cuts: Sequence[int]) -> float:
    """fit % of ``model`` on the held-out tails, each record simulated from its start."""
    y_hat = simulate_records(model, records)
    y = np.concatenate([r[1][c:] for r, c in zip(records, cuts, strict=True)])
    return fit_percent(y, np.concatenate([yh[c:] for yh, c in zip(y_hat, cuts, strict=True)]))


def select_hysteresis(
    records: Sequence[Record],
    opts: IdentifyOptions,
    virgin: Record,
    sample_period: float | None,
    rest: float | None = None,
    progress: Any = None,
) -> tuple[Candidate, list[dict[str, Any]]]:
    """Choose the candidate by held-out fit (module docstring); (candidate, table).

    ``sample_period``: s, or None when the records have different sample rates (no
    rate-dependent candidates).  ``progress``: optional callable(str) for long searches.
    The table has one row per candidate: label, model, n_operators, delay, pole,
    n_params, fit_train_pct, fit_held_out_pct, chosen; the first row also carries the
    :func:`data_evidence` (key ``evidence``).
    """
    cuts = split_records(records, float(opts.holdout_fraction))
    train = [(x[:c], y[:c]) for (x, y), c in zip(records, cuts, strict=True)]
    evidence = data_evidence(records)
    cands = candidates(opts, sample_period is not None, evidence)
    rows: list[dict[str, Any]] = []
    ts = float(sample_period) if sample_period is not None else 1.0
    cache: dict = {}
    for i, cand in enumerate(cands):
        try:
            model, fit_tr = fit_candidate(cand, train, opts, virgin, ts, rest, cache)
        except ValueError:
            continue  # e.g. too few loading samples for n thresholds
        rows.append(
            {
                "label": cand.label(),
                "model": cand.model,
                "n_operators": cand.n_operators,
                "delay": cand.delay,
                "pole": cand.pole,
                "n_params": cand.n_params(opts),
                "fit_train_pct": float(fit_tr),
                "fit_held_out_pct": held_out_fit(model, records, cuts),
                "chosen": False,
                "_cand": cand,
            }
        )
        if progress is not None and (i + 1) % 20 == 0:
            progress(f"hysteresis selection: {i + 1}/{len(cands)} candidates")
    if not rows:
        raise ValueError("no hysteresis candidate could be fitted")
    best = max(r["fit_held_out_pct"] for r in rows)
    ok = [r for r in rows if r["fit_held_out_pct"] >= best - float(opts.selection_tol_pct)]
    pick = min(ok, key=lambda r: (r["n_params"], -r["fit_held_out_pct"]))
    pick["chosen"] = True
    chosen = pick["_cand"]
    for r in rows:
        del r["_cand"]
    rows[0]["evidence"] = evidence
    return chosen, rows


def format_table(rows: Sequence[dict[str, Any]], top: int = 12) -> list[str]:
    """The held-out table, best held-out fit first (at most ``top`` rows + the chosen)."""
    order = sorted(rows, key=lambda r: -r["fit_held_out_pct"])
    shown = order[:top] + [r for r in order[top:] if r["chosen"]]
    lines = []
    ev = rows[0].get("evidence") if rows else None
    if ev:
        lines.append(
            f"data: {ev['reversals']} reversals, displacement lags them by "
            f"{ev['reversal_lag_samples']:g} samples (rate dependent: {ev['rate_dependent']}), "
            f"reversal levels spread {100 * ev['reversal_level_spread']:.3g} % of the range"
        )
    lines.append("candidate                                  params  fit train %  fit held-out %")
    for r in shown:
        mark = "  <- chosen" if r["chosen"] else ""
        lines.append(
            f"{r['label']:<42} {r['n_params']:>6}  {r['fit_train_pct']:>11.3f}  "
            f"{r['fit_held_out_pct']:>14.3f}{mark}"
        )
    return lines
