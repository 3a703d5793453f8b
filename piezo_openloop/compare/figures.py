"""The docs/models.md s.6 figures of one run, per scenario kind and per branch.

Every figure is computed with :mod:`piezo_openloop.core.metrics` (the one definition of
each); this module only picks the samples each figure is taken over:

- every kind with a reference: tracking error range y - y_r (m) and in % of the stroke
  (peak-to-peak of the reference unless given), fit % of the displacement to the
  reference (``metrics.fit_percent(y=reference, y_hat=displacement)``);
- ``periodic``: the error range per branch (rising / falling reference);
- ``step``: per step, overshoot %, settling time to the 2 % band (s), creep drift over
  the hold (m and % of the step), error at the end of the hold; the tracking error range
  is taken over the holds (from ``creep_t0_s`` after each step), not over the jumps;
- ``sweep``: harmonic response reference -> displacement, resonance peak (dB) relative
  to the static gain (the gain at the lowest frequency);
- ``hold``: creep drift over the record.

Figures that cannot be computed are None, with the reason in ``unavailable`` or
``notes``.  SI units: m, s, Hz; names end in their unit (``_m``, ``_s``, ``_pct``...).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.io import RunData

from .scenario import Scenario, step_indices, sweep_segments

Figure = float | None


@dataclass
class FigureOptions:
    """How the figures are taken.

    Attributes:
        skip_s: s ignored at the start of the record for the error figures of periodic,
            sweep and hold runs (e.g. the ringing of an initial jump to the offset).
        stroke_m: m, the stroke for "% of stroke"; default the reference's peak-to-peak.
        band: settling band, a fraction of the step (docs/models.md s.6: 0.02).
        creep_t0_s: s after a step where creep drift starts (y(t0 after the step)).
        step_window_s: s after a step over which overshoot and settling are taken (the
            final value is the mean of its last 5 %), so that creep over a long hold does
            not move the final value.
    """

    skip_s: float = 0.0
    stroke_m: float | None = None
    band: float = 0.02
    creep_t0_s: float = 0.05
    step_window_s: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.skip_s) and self.skip_s >= 0):
            raise ValueError(f"skip_s: must be >= 0, got {self.skip_s}")
        if self.stroke_m is not None and not (np.isfinite(self.stroke_m) and self.stroke_m > 0):
            raise ValueError(f"stroke_m: must be positive, got {self.stroke_m}")
        if not 0 < self.band < 1:
            raise ValueError(f"band: must be in (0, 1), got {self.band}")
        if not (np.isfinite(self.creep_t0_s) and self.creep_t0_s >= 0):
            raise ValueError(f"creep_t0_s: must be >= 0, got {self.creep_t0_s}")
        if not (np.isfinite(self.step_window_s) and self.step_window_s > 0):
            raise ValueError(f"step_window_s: must be positive, got {self.step_window_s}")


@dataclass
class RunFigures:
    """The figures of one run.

    Attributes:
        summary: headline figures, name -> value (SI units, % where named) or None.
        steps: per step (step runs): t_step_s, t_end_s, from_m, to_m, overshoot_pct,
            settling_time_s, creep_drift_m, creep_drift_pct_step, final_error_m.
        harmonic: sweep runs: freqs_hz, gain (m/m), phase_rad (lists); {} otherwise.
        unavailable: figure -> why it could not be computed (e.g. no reference).
        notes: anything else worth saying about how the figures were taken.
    """

    summary: dict[str, Figure] = field(default_factory=dict)
    steps: list[dict[str, Figure]] = field(default_factory=list)
    harmonic: dict[str, list[float]] = field(default_factory=dict)
    unavailable: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


NEEDS_REFERENCE: dict[str, tuple[str, ...]] = {
    "periodic": ("tracking error range", "fit %", "error per branch (rising/falling)"),
    "step": ("step times: overshoot, settling time, creep drift per hold", "fit %"),
    "sweep": ("tracking error range", "fit %", "harmonic response and resonance peak"),
    "hold": ("tracking error range",),
    "unknown": ("scenario kind", "tracking error range", "fit %"),
}


def _try(notes: list[str], what: str, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
    """fn(*args, **kw), or None with a note when the metric refuses the data."""
    try:
        return fn(*args, **kw)
    except ValueError as exc:
        notes.append(f"{what}: not computed ({exc})")
        return None


def _finite_max(values: list[Figure], key: Callable[[float], float] = float) -> Figure:
    kept = [v for v in values if v is not None]
    return max(kept, key=key) if kept else None


def _error_figures(
    out: dict[str, Figure], y: np.ndarray, r: np.ndarray, stroke: float | None, prefix: str = ""
) -> None:
    """Error range (m) and % of stroke into ``out`` (metrics.error_range /
    metrics.error_percent_of_stroke)."""
    lo, hi = metrics.error_range(y, r)
    out[f"{prefix}error_min_m"], out[f"{prefix}error_max_m"] = lo, hi
    if stroke:
        plo, phi = metrics.error_percent_of_stroke(y, r, stroke)
        out[f"{prefix}error_min_pct_stroke"] = plo
        out[f"{prefix}error_max_pct_stroke"] = phi
        out[f"{prefix}error_max_abs_pct_stroke"] = max(abs(plo), abs(phi))


def _stroke(r: np.ndarray, options: FigureOptions) -> float | None:
    if options.stroke_m is not None:
        return float(options.stroke_m)
    span = float(np.ptp(r))
    return span if span > 0 else None


def _after_skip(t: np.ndarray, options: FigureOptions) -> np.ndarray:
    keep = t >= t[0] + options.skip_s
    if not np.any(keep):
        raise ValueError(f"skip_s: {options.skip_s} s skips the whole record")
    return keep


def _error_summary(fig: RunFigures, t, y, r, options: FigureOptions) -> None:
    """Error range, % of stroke and fit % after ``skip_s``, into ``fig.summary``."""
    keep = _after_skip(t, options)
    y, r = y[keep], r[keep]
    stroke = _stroke(r, options)
    fig.summary["stroke_m"] = stroke
    _error_figures(fig.summary, y, r, stroke)
    fig.summary["fit_pct"] = _try(fig.notes, "fit %", metrics.fit_percent, r, y)


def _periodic(fig: RunFigures, t, y, r, options: FigureOptions) -> None:
    _error_summary(fig, t, y, r, options)
    keep = _after_skip(t, options)
    y, r = y[keep], r[keep]
    stroke = fig.summary["stroke_m"]
    for branch, (lo, hi) in metrics.branch_error_ranges(r, y - r).items():
        lo_f = None if np.isnan(lo) else lo
        hi_f = None if np.isnan(hi) else hi
        fig.summary[f"{branch}_error_min_m"] = lo_f
        fig.summary[f"{branch}_error_max_m"] = hi_f
        if stroke and lo_f is not None and hi_f is not None:
            fig.summary[f"{branch}_error_max_abs_pct_stroke"] = (
                100.0 * max(abs(lo_f), abs(hi_f)) / stroke
            )


def _step(fig: RunFigures, t, y, r, options: FigureOptions, sample_rate_hz: float) -> None:
    min_flat = max(10, round(0.005 * sample_rate_hz))
    idx = step_indices(r, min_flat)
    if idx.size == 0:
        fig.unavailable["steps"] = "no step found in the reference (flat for >= 10 samples)"
        return
    bounds = [0, *idx.tolist(), t.size]
    held = np.zeros(t.size, dtype=bool)  # samples of the holds, from t0 after each step
    for j, k in enumerate(idx.tolist()):
        prev, nxt = bounds[j], bounds[j + 2]
        t_step = float(t[k])
        lo = k - max(1, round(0.05 * (k - prev)))  # initial: the end of the previous hold
        hi = min(nxt, int(np.searchsorted(t, t_step + options.step_window_s, side="right")))
        ts, ys = t[lo:hi], y[lo:hi]
        what = f"step {j + 1} at {t_step:g} s"
        step: dict[str, Figure] = {
            "t_step_s": t_step,
            "t_end_s": float(t[nxt - 1]),
            "from_m": float(r[k - 1]),
            "to_m": float(r[k]),
        }
        step["overshoot_pct"] = _try(
            fig.notes, f"{what} overshoot", metrics.overshoot_percent, ts, ys, t_step
        )
        step["settling_time_s"] = _try(
            fig.notes,
            f"{what} settling time",
            metrics.settling_time,
            ts,
            ys,
            band=options.band,
            t_step=t_step,
        )
        th, yh = t[k:nxt], y[k:nxt]
        t0 = options.creep_t0_s
        drift = None
        if t_step + t0 <= th[-1]:
            drift = _try(
                fig.notes,
                f"{what} creep drift",
                metrics.creep_drift,
                th,
                yh,
                t_step,
                t0=t0,
                window=min(0.02, 0.5 * t0) if t0 > 0 else 0.0,
            )
            held[k:nxt] |= th >= t_step + t0
        else:
            fig.notes.append(f"{what}: hold shorter than creep_t0_s = {t0} s, no creep drift")
        size = step["to_m"] - step["from_m"]
        step["creep_drift_m"] = drift
        step["creep_drift_pct_step"] = None if drift is None else 100.0 * drift / size
        m = max(1, round(0.05 * (nxt - k)))
        step["final_error_m"] = float(np.mean(yh[-m:] - r[k:nxt][-m:]))
        fig.steps.append(step)
    s = fig.summary
    s["steps"] = float(len(fig.steps))
    s["overshoot_max_pct"] = _finite_max([st["overshoot_pct"] for st in fig.steps])
    s["settling_time_max_s"] = _finite_max([st["settling_time_s"] for st in fig.steps])
    s["creep_drift_max_abs_m"] = _finite_max([st["creep_drift_m"] for st in fig.steps], abs)
    s["creep_drift_max_abs_pct_step"] = _finite_max(
        [st["creep_drift_pct_step"] for st in fig.steps], abs
    )
    stroke = _stroke(r, options)
    s["stroke_m"] = stroke
    if np.any(held):
        _error_figures(s, y[held], r[held], stroke, prefix="hold_")
    s["fit_pct"] = _try(fig.notes, "fit %", metrics.fit_percent, r, y)


def _sweep(fig: RunFigures, t, y, r, options: FigureOptions, scenario: Scenario) -> None:
    _error_summary(fig, t, y, r, options)
    keep = _after_skip(t, options)
    t, y, r = t[keep], y[keep], r[keep]
    params = scenario.params
    if scenario.type == "multisine" and params.get("frequencies_hz"):
        freqs = np.asarray(params["frequencies_hz"], dtype=float)
        start = max(float(params.get("start_time_s", 0.0)), float(t[0]))
        segments = [(start, float(t[-1]))] * freqs.size
        settle = 0.2
    else:
        freqs, segments = sweep_segments(t, r)
        settle = 0.0
    if freqs.size == 0:
        fig.unavailable["harmonic response"] = "fewer than 4 reversals in the reference"
        return
    result = _try(
        fig.notes,
        "harmonic response",
        metrics.harmonic_response,
        t,
        r,
        y,
        freqs,
        segments=segments,
        settle_fraction=settle,
    )
    if result is None:
        return
    gains, phases = result
    order = np.argsort(freqs)
    freqs, gains, phases = freqs[order], gains[order], phases[order]
    fig.harmonic = {
        "freqs_hz": freqs.tolist(),
        "gain": gains.tolist(),
        "phase_rad": phases.tolist(),
    }
    static = float(gains[0])
    fig.summary["static_gain_m_per_m"] = static
    fig.summary["resonance_peak_db"] = _try(
        fig.notes, "resonance peak", metrics.resonance_peak_db, freqs, gains, static
    )
    fig.summary["resonance_frequency_hz"] = float(freqs[int(np.argmax(gains))])


def _hold_drift(fig: RunFigures, t, y, options: FigureOptions) -> None:
    keep = _after_skip(t, options)
    t, y = t[keep], y[keep]
    t0 = options.creep_t0_s
    fig.summary["creep_drift_m"] = _try(
        fig.notes,
        "creep drift",
        metrics.creep_drift,
        t,
        y,
        float(t[0]),
        t0=t0,
        window=min(0.02, 0.5 * t0) if t0 > 0 else 0.0,
    )


def _hold(fig: RunFigures, t, y, r, options: FigureOptions) -> None:
    _hold_drift(fig, t, y, options)
    keep = _after_skip(t, options)
    y, r = y[keep], r[keep]
    level = float(np.mean(np.abs(r)))
    stroke = options.stroke_m if options.stroke_m is not None else (level or None)
    fig.summary["stroke_m"] = stroke
    _error_figures(fig.summary, y, r, stroke)
    drift = fig.summary["creep_drift_m"]
    if drift is not None and stroke:
        fig.summary["creep_drift_pct_stroke"] = 100.0 * drift / stroke


def run_figures(
    run: RunData, scenario: Scenario, options: FigureOptions | None = None
) -> RunFigures:
    """The s.6 figures of ``run`` (displacement against reference) for its scenario kind.

    ``run`` must hold a displacement without NaN (drop missing samples first); without a
    reference, only the figures that do not need it are computed and ``unavailable``
    names the others.
    """
    options = options or FigureOptions()
    if run.displacement is None:
        raise ValueError("run: no displacement signal")
    t, y = run.time, run.displacement
    fig = RunFigures()
    kind = scenario.kind
    if run.reference is None:
        name = run.source or "the run"
        for what in NEEDS_REFERENCE.get(kind, NEEDS_REFERENCE["unknown"]):
            fig.unavailable[what] = f"needs a reference signal ({name} has none)"
        fig.summary["displacement_min_m"] = float(np.min(y))
        fig.summary["displacement_max_m"] = float(np.max(y))
        if kind == "hold":
            _hold_drift(fig, t, y, options)
        return fig
    r = run.reference
    if kind == "periodic":
        _periodic(fig, t, y, r, options)
    elif kind == "step":
        _step(fig, t, y, r, options, float(run.sample_rate_hz or 0.0))
    elif kind == "sweep":
        _sweep(fig, t, y, r, options, scenario)
    elif kind == "hold":
        _hold(fig, t, y, r, options)
    else:
        raise ValueError(f"scenario.kind: unknown kind '{kind}'")
    return fig


def differences(run: RunFigures, baseline: RunFigures) -> dict[str, Any]:
    """run - baseline for every summary figure and every per-step figure both have
    (None where either is None or not finite)."""

    def diff(a: Figure, b: Figure) -> Figure:
        if a is None or b is None or not (np.isfinite(a) and np.isfinite(b)):
            return None
        return float(a) - float(b)

    summary = {
        k: diff(v, baseline.summary[k]) for k, v in run.summary.items() if k in baseline.summary
    }
    steps = [
        {k: diff(v, sb[k]) for k, v in sr.items() if k in sb}
        for sr, sb in zip(run.steps, baseline.steps, strict=False)
    ]
    return {"summary": summary, "steps": steps}
