"""Score an identified model on records it was not fitted on (no ROS import).

``piezo-openloop validate`` and ``calibrate`` use it.  The model's forward chain
(docs/models.md s.1: hysteresis V -> m, or the straight line ``static_gain_m_per_v``;
then the linear creep model; then the linear part ``linear`` (dead time, lag, modes) or
the lightly damped mode of ``shaper``, unit gain) is run
over the record's drive from its initial state and compared with the measured
displacement:

- fit % = 100 (1 - rms(y - y_model) / std(y)) (docs/models.md s.6, as ``predict_run``);
- ``sensor_offset_m``: the identification records' sensor offset (m, the model file's
  ``# sensor_offset_m``; docs/models.md s.1 "Reference frame": the model predicts
  displacement from rest) is added to the prediction: nothing taken from the record;
- with the tare, the record's sensor offset c = mean(y - y_model) (m; one constant, the
  least-squares one) is added to the prediction first; the figure without it is kept
  beside it (``fit_raw_pct``); the offset reported is the whole one (c plus
  ``sensor_offset_m``);
- the largest |y - y_model| in % of the record's stroke (peak-to-peak of y);
- per-part residuals: rms and largest |residual| (% of stroke) over three windows of the
  drive (:func:`part_windows`): ``dynamics`` (the ``DYNAMICS_WINDOW_S`` after each jump of
  the drive), ``creep`` (the rest of every hold) and ``hysteresis`` (where the drive
  moves).

``score_from`` scores only the samples from that time on (s): the model still runs from
the record's start, so its state there is the one the record left (held-out tail of a
record, as ``calibrate`` validates).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from scipy.signal import lfilter

from piezo_openloop.core.creep import creep_model_output
from piezo_openloop.core.dynamics import SecondOrderModel
from piezo_openloop.core.hysteresis import static_model
from piezo_openloop.core.metrics import fit_percent
from piezo_openloop.identify.checks import check_signals, run_name
from piezo_openloop.io.run_data import RunData

#: after a jump of the drive, this long (s) is the dynamics window
DYNAMICS_WINDOW_S = 0.05
#: a jump: one sample's change of the drive above this share of its range
JUMP_SHARE = 0.02
#: a hold: the drive changes less than this share of its range per sample
HOLD_SHARE = 1e-6
WINDOWS = ("hysteresis", "creep", "dynamics")


def forward_prediction(
    params: Mapping[str, Any], v: np.ndarray, sample_period: float
) -> np.ndarray:
    """Displacement (m) the model tree ``params`` predicts for the drive ``v`` (V) at
    ``sample_period`` (s), from rest: hysteresis (or the static gain), then the linear
    creep model about its first input, then the linear part ``linear`` (dead time, lag,
    modes: :mod:`piezo_openloop.identify.linear_params`) or, without it, the mode of
    ``shaper`` (unit gain, ZOH, the measurement closing each hold interval), about its
    first input."""
    v = np.asarray(v, dtype=float)
    model = static_model(params)
    model.reset()
    y = np.asarray(model.process(v), dtype=float)
    creep = params.get("creep")
    if creep is not None:
        if creep.get("type") != "linear":
            raise ValueError(f"creep: type {creep.get('type')!r} cannot be predicted (linear only)")
        y = creep_model_output(creep, y - y[0], sample_period) + y[0]
    linear = params.get("linear")
    shaper = params.get("shaper")
    if linear is not None:  # dead time, lag and modes (docs/models.md s.1 "Model file")
        from piezo_openloop.identify.linear_params import linear_from_params

        dyn = linear_from_params(linear, sample_period)
        y = dyn.apply((y - y[0])[None, :])[0] + y[0]
    elif shaper is not None and "wn" in shaper:
        tf = SecondOrderModel(float(shaper["wn"]), float(shaper["zeta"])).to_discrete(sample_period)
        y = lfilter(tf.b[1:], tf.a, y - y[0]) + y[0]
    return y


def part_windows(v: np.ndarray, fs: float) -> dict[str, np.ndarray]:
    """Boolean masks of the three windows of the drive ``v`` (V) at ``fs`` (Hz): module
    docstring.  Every sample is in exactly one window."""
    v = np.asarray(v, dtype=float)
    span = float(np.ptp(v)) or 1.0
    dv = np.abs(np.diff(v, prepend=v[:1]))
    dyn = np.zeros(v.size, dtype=bool)
    width = max(1, round(DYNAMICS_WINDOW_S * fs))
    for k in np.flatnonzero(dv > JUMP_SHARE * span):
        dyn[k : k + width] = True
    hold = (dv <= HOLD_SHARE * span) & ~dyn
    return {"hysteresis": ~dyn & ~hold, "creep": hold, "dynamics": dyn}


@dataclass(frozen=True)
class Score:
    """How well a model predicts one record (module docstring).  Errors in % of the
    record's stroke (``stroke_m``, m); ``parts``: window -> {samples, rms_pct, max_pct}."""

    name: str
    samples: int
    fit_pct: float
    fit_raw_pct: float
    sensor_offset_m: float
    tared: bool
    max_error_pct: float
    rms_error_pct: float
    stroke_m: float
    parts: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def score_prediction(
    name: str,
    v: np.ndarray,
    y: np.ndarray,
    y_model: np.ndarray,
    fs: float,
    tare: bool,
    mask: np.ndarray | None = None,
) -> Score:
    """Score ``y_model`` against ``y`` (m) for the drive ``v`` (V) at ``fs`` (Hz) over the
    samples of ``mask`` (all when None); ``tare``: the sensor offset is estimated there."""
    keep = np.ones(y.size, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    ys, ms = y[keep], y_model[keep]
    if ys.size < 2:
        raise ValueError(f"{name}: fewer than 2 samples to score")
    offset = float(np.mean(ys - ms)) if tare else 0.0
    raw = fit_percent(ys, ms)
    err = ys - ms - offset
    stroke = float(np.ptp(ys)) or 1.0
    parts: dict[str, dict[str, float]] = {}
    for part, window in part_windows(v, fs).items():
        e = err[window[keep]]
        parts[part] = {
            "samples": int(e.size),
            "rms_pct": float(100 * np.sqrt(np.mean(e**2)) / stroke) if e.size else float("nan"),
            "max_pct": float(100 * np.max(np.abs(e)) / stroke) if e.size else float("nan"),
        }
    return Score(
        name=name,
        samples=int(ys.size),
        fit_pct=fit_percent(ys, ms + offset),
        fit_raw_pct=raw,
        sensor_offset_m=offset,
        tared=tare,
        max_error_pct=float(100 * np.max(np.abs(err)) / stroke),
        rms_error_pct=float(100 * np.sqrt(np.mean(err**2)) / stroke),
        stroke_m=stroke,
        parts=parts,
    )


def recorded(run: RunData) -> tuple[np.ndarray, np.ndarray, float]:
    """(drive V, displacement m, fs Hz) of ``run``, samples with a missing value dropped
    (a best-effort sensor may lose some)."""
    name = run_name(run, 0)
    if run.voltage is not None and run.displacement is not None:
        lost = np.isnan(run.voltage) | np.isnan(run.displacement)
        if lost.any():
            run = run.select(~lost)
    _, v, y = check_signals(run, name)
    return v, y, float(run.sample_rate_hz)


def score_run(
    params: Mapping[str, Any],
    run: RunData,
    tare: bool = False,
    score_from: float = 0.0,
    name: str | None = None,
    sensor_offset_m: float = 0.0,
) -> Score:
    """Score the model tree ``params`` on ``run`` from ``score_from`` (s) on, the
    identification's ``sensor_offset_m`` (m) added to the prediction (module docstring)."""
    v, y, fs = recorded(run)
    mask = None
    if score_from > 0:
        mask = np.arange(v.size) >= round(score_from * fs)
    y_model = forward_prediction(params, v, 1.0 / fs) + float(sensor_offset_m)
    s = score_prediction(name or run_name(run, 0), v, y, y_model, fs, tare, mask)
    return replace(s, sensor_offset_m=s.sensor_offset_m + float(sensor_offset_m))


def baseline_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """The linear baseline of a model: V = y / k, i.e. the forward model y = k V with the
    model's ``static_gain_m_per_v`` k and nothing else."""
    return {"static_gain_m_per_v": float(params["static_gain_m_per_v"])}


def score_table(scores: list[Score], baseline: list[Score] | None = None) -> str:
    """A markdown table of ``scores`` (and the linear baseline's beside them)."""
    head = "| record | samples | fit % | fit % (no tare) | max error % of stroke | "
    head += "hysteresis / creep / dynamics max % |"
    if baseline:
        head += " baseline fit % | baseline max error % |"
    cols = head.count("|") - 1
    lines = [head, "|" + "---|" * cols]
    for i, s in enumerate(scores):
        parts = " / ".join(
            "-" if not s.parts[w]["samples"] else f"{s.parts[w]['max_pct']:.2f}" for w in WINDOWS
        )
        row = (
            f"| {s.name} | {s.samples} | {s.fit_pct:.2f} | {s.fit_raw_pct:.2f} | "
            f"{s.max_error_pct:.2f} | {parts} |"
        )
        if baseline:
            b = baseline[i]
            row += f" {b.fit_pct:.2f} | {b.max_error_pct:.2f} |"
        lines.append(row)
    return "\n".join(lines)


__all__ = [
    "DYNAMICS_WINDOW_S",
    "Score",
    "baseline_params",
    "forward_prediction",
    "part_windows",
    "recorded",
    "score_prediction",
    "score_run",
    "score_table",
]
