"""Data checks and run classification for offline identification (no ROS import).

Every check raises :class:`IdentificationError` (a ValueError) with a one-line message
that starts with the run's name (its file, or ``run N`` when built in memory) and says
what is missing, so the CLI can print it as is and exit with status 2.

Signals used: ``RunData.voltage`` (drive voltage, V, the model input) and
``RunData.displacement`` (m, the output), on the run's ``time`` grid (s).

Classification of an unlabelled run (:func:`classify_run`), from the voltage alone:

- a single voltage step held to the end of the record (:func:`find_step`):
  ``creep`` when the hold lasts at least ``min_hold_s`` (60 s by default), and
  ``dynamics`` when the sample rate is at least 1 kHz (a long hold sampled fast
  informs both); a short hold below 1 kHz informs nothing;
- otherwise a slow periodic excitation with at least one reversal
  (:func:`count_reversals`, reversals of at least 5 % of the voltage range) whose mean
  time between reversals is at least 1 s (0.5 Hz or slower, docs/models.md s.2 uses 0.1 Hz):
  ``hysteresis``;
- anything else informs nothing and must be labelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezo_openloop.core.hysteresis.play import play_operator
from piezo_openloop.errors import IdentificationError
from piezo_openloop.io.run_data import RunData

PARTS: tuple[str, ...] = ("hysteresis", "creep", "dynamics")

#: lowest sample rate (Hz) each part can be identified from: hysteresis loops need tens
#: of samples per branch, the log creep model resolves t0 = 0.05 s (docs/models.md s.3), and
#: the oscillation of docs/models.md s.4 lives in the first 50 ms (kHz modes).
MIN_SAMPLE_RATE_HZ: dict[str, float] = {"hysteresis": 10.0, "creep": 20.0, "dynamics": 1000.0}
MIN_SAMPLES = 100  # any run
MIN_SAMPLES_PER_PERIOD = 8  # dynamics: samples per damped oscillation period
REVERSAL_FRACTION = 0.05  # a reversal is a change of direction of >= 5 % of the range
SLOW_REVERSAL_INTERVAL_S = 1.0  # classification: mean time between reversals
SATURATION_FRACTION = 0.05  # periodic runs: samples pinned at an extreme
STEP_SATURATION_FRACTION = 0.5  # step runs: post-step samples pinned at the extreme
STEP_TOLERANCE = 0.05  # before/after the step the voltage stays within 5 % of the step
STEP_MAX_RISE_S = 5e-3  # a step rises 10 -> 90 % within max(3 samples, 5 ms)


def run_name(run: RunData, index: int) -> str:
    """The run's file (``RunData.source``), else ``run N`` (N counted from 1)."""
    return run.source if run.source else f"run {index + 1}"


@dataclass(frozen=True)
class StepInfo:
    """A voltage step found in a run: sample index of the first sample at the new level,
    its time ``t_step`` (s), the levels before/after (V) and the hold duration (s)."""

    index: int
    t_step: float
    v_before: float
    v_after: float
    hold_s: float

    @property
    def size(self) -> float:
        """v_after - v_before (V)."""
        return self.v_after - self.v_before


def check_signals(run: RunData, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, voltage V, displacement m) of ``run``; raises when missing or not finite.

    Also refuses runs with fewer than ``MIN_SAMPLES`` samples ("too short").
    """
    volts = run.voltage
    if volts is None:
        raise IdentificationError(
            f"{name}: no voltage recorded (need drive_voltage or voltage_command; "
            "CSV column 'voltage')"
        )
    disp = run.displacement
    if disp is None:
        raise IdentificationError(f"{name}: no displacement recorded (CSV column 'displacement')")
    t = np.asarray(run.time, dtype=float)
    if t.size < MIN_SAMPLES:
        raise IdentificationError(
            f"{name}: too short, {t.size} samples (need at least {MIN_SAMPLES})"
        )
    for label, arr in (("voltage", volts), ("displacement", disp)):
        bad = ~np.isfinite(arr)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise IdentificationError(
                f"{name}: {label} has {int(bad.sum())} NaN/inf samples (first at t = "
                f"{t[k]:.6g} s); drop or repair them (RunData.drop_missing) before identifying"
            )
    return t, np.asarray(volts, dtype=float), np.asarray(disp, dtype=float)


def check_sample_rate(run: RunData, name: str, part: str) -> float:
    """Sample rate (Hz) of ``run``; raises if below ``MIN_SAMPLE_RATE_HZ[part]``."""
    fs = float(run.sample_rate_hz or 0.0)
    need = MIN_SAMPLE_RATE_HZ[part]
    if not fs >= need:
        raise IdentificationError(
            f"{name}: sample rate {fs:.6g} Hz is too low for {part} identification "
            f"(need at least {need:.6g} Hz)"
        )
    return fs


def count_reversals(x: np.ndarray, fraction: float = REVERSAL_FRACTION) -> np.ndarray:
    """Indices where ``x`` reverses direction by at least ``fraction`` of its range.

    A play operator of threshold r = fraction * ptp(x) / 2 only moves when x has gone
    2 r past its last turning point, so its direction changes are exactly the
    reversals larger than 2 r (noise below that is ignored).
    """
    span = float(np.ptp(x))
    if span == 0:
        return np.empty(0, dtype=int)
    z = play_operator(x, 0.5 * fraction * span, float(x[0]))
    dz = np.diff(z)
    moving = np.flatnonzero(dz != 0)
    if moving.size < 2:
        return np.empty(0, dtype=int)
    sign = np.sign(dz[moving])
    flips = np.flatnonzero(sign[1:] != sign[:-1])
    return moving[flips] + 1  # the last sample of the old direction


def _pinned_fraction(y: np.ndarray) -> float:
    """Largest fraction of samples equal (to 1e-9 of the range) to the max or the min."""
    span = float(np.ptp(y))
    if span == 0:
        return 1.0
    tol = 1e-9 * span
    at_max = np.count_nonzero(y >= np.max(y) - tol)
    at_min = np.count_nonzero(y <= np.min(y) + tol)
    return max(at_max, at_min) / y.size


def check_not_saturated(name: str, label: str, y: np.ndarray, limit: float) -> None:
    """Raise if more than ``limit`` of the samples of ``y`` sit flat at an extreme."""
    if y.size > 1 and float(np.ptp(y)) == 0.0:
        raise IdentificationError(
            f"{name}: {label} is exactly constant ({y[0]:.6g}) over all {y.size} samples: "
            "a sensor at a rail or a noise-free record with nothing to fit (no creep, no "
            "motion); record a run in which it moves"
        )
    frac = _pinned_fraction(y)
    if frac > limit:
        raise IdentificationError(
            f"{name}: {label} is saturated, flat at a rail for {100 * frac:.3g} % of the "
            f"samples (limit {100 * limit:.3g} %)"
        )


def find_step(t: np.ndarray, x: np.ndarray) -> StepInfo | str:
    """The single step of ``x`` held to the end of the record, or the reason there is none.

    Levels: medians of the samples below and above mid-range.  The step is where x
    first passes half way; it must rise 10 -> 90 % within max(3 samples, 5 ms), and x
    must stay within 5 % of the step of its level before and after it.  At least one
    sample must precede the step (the rest state).
    """
    span = float(np.ptp(x))
    if span == 0:
        return "the voltage is constant"
    mid = 0.5 * (float(np.max(x)) + float(np.min(x)))
    low = float(np.median(x[x <= mid]))
    high = float(np.median(x[x > mid]))
    v0, v1 = (low, high) if x[0] <= mid else (high, low)
    dv = v1 - v0
    rel = (x - v0) / dv  # 0 before, 1 after
    k_half = int(np.argmax(rel > 0.5))
    if k_half == 0:
        return "the record starts at the stepped level (no sample before the step)"
    after90 = np.flatnonzero(rel[k_half:] >= 0.9)
    before10 = np.flatnonzero(rel[:k_half] <= 0.1)
    if after90.size == 0 or before10.size == 0:
        return "the voltage does not settle at its levels"
    k_start = int(before10[-1])
    k_end = k_half + int(after90[0])
    ts = float(np.median(np.diff(t)))
    if t[k_end] - t[k_start] > max(3 * ts, STEP_MAX_RISE_S) + 1e-12:
        return f"the voltage takes {t[k_end] - t[k_start]:.3g} s to rise (not a step)"
    if np.any(np.abs(rel[: k_start + 1]) > STEP_TOLERANCE):
        return "the voltage is not held constant before the step"
    if np.any(np.abs(rel[k_end:] - 1.0) > STEP_TOLERANCE):
        return "the voltage is not held constant after the step (several steps or a ramp)"
    k_step = k_start + 1
    return StepInfo(k_step, float(t[k_step]), v0, v1, float(t[-1] - t[k_step]))


def require_step(t: np.ndarray, x: np.ndarray, name: str, part: str) -> StepInfo:
    """:func:`find_step`, raising ``IdentificationError`` ("no step") when there is none."""
    step = find_step(t, x)
    if isinstance(step, str):
        raise IdentificationError(f"{name}: no voltage step for {part} identification ({step})")
    return step


def check_hysteresis_run(run: RunData, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checks for a hysteresis run: finite, long enough, rate, reversal, not saturated."""
    t, x, y = check_signals(run, name)
    fs = check_sample_rate(run, name, "hysteresis")
    rev = count_reversals(x)
    if rev.size == 0:
        raise IdentificationError(
            f"{name}: no reversal of the voltage (a monotonic record shows no hysteresis "
            "loop; need a triangle or sine with at least one turning point)"
        )
    gaps = np.diff(np.concatenate([[0], rev, [x.size - 1]]))
    if np.min(gaps) < 20:
        raise IdentificationError(
            f"{name}: sample rate {fs:.6g} Hz is too low for hysteresis identification "
            f"(only {int(np.min(gaps))} samples between reversals, need at least 20)"
        )
    check_not_saturated(name, "voltage", x, SATURATION_FRACTION)
    check_not_saturated(name, "displacement", y, SATURATION_FRACTION)
    return t, x, y


def check_creep_run(
    run: RunData, name: str, min_hold_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, StepInfo]:
    """Checks for a creep run: one step held >= ``min_hold_s``, rate, not saturated."""
    t, x, y = check_signals(run, name)
    check_sample_rate(run, name, "creep")
    step = require_step(t, x, name, "creep")
    if step.hold_s < min_hold_s:
        raise IdentificationError(
            f"{name}: hold too short for creep identification ({step.hold_s:.4g} s after "
            f"the step, need at least {min_hold_s:.4g} s)"
        )
    check_not_saturated(name, "displacement", y[step.index :], STEP_SATURATION_FRACTION)
    return t, x, y, step


def check_dynamics_run(
    run: RunData, name: str, min_after_s: float = 0.02
) -> tuple[np.ndarray, np.ndarray, np.ndarray, StepInfo]:
    """Checks for a dynamics run: one fast step, >= 1 kHz, >= 20 ms recorded after it."""
    t, x, y = check_signals(run, name)
    check_sample_rate(run, name, "dynamics")
    step = require_step(t, x, name, "dynamics")
    if step.hold_s < min_after_s:
        raise IdentificationError(
            f"{name}: too short after the step for dynamics identification "
            f"({step.hold_s:.4g} s, need at least {min_after_s:.4g} s)"
        )
    check_not_saturated(name, "displacement", y[step.index :], STEP_SATURATION_FRACTION)
    return t, x, y, step


def classify_run(run: RunData, name: str, min_hold_s: float = 60.0) -> tuple[str, ...]:
    """The parts an unlabelled run can inform (rules in the module docstring).

    Raises ``IdentificationError`` for missing/non-finite signals or a too short record;
    returns ``()`` when the run fits no rule.
    """
    t, x, _ = check_signals(run, name)
    fs = float(run.sample_rate_hz or 0.0)
    step = find_step(t, x)
    if isinstance(step, StepInfo):
        parts = []
        if step.hold_s >= min_hold_s and fs >= MIN_SAMPLE_RATE_HZ["creep"]:
            parts.append("creep")
        if fs >= MIN_SAMPLE_RATE_HZ["dynamics"]:
            parts.append("dynamics")
        return tuple(parts)
    rev = count_reversals(x)
    if rev.size >= 1 and fs >= MIN_SAMPLE_RATE_HZ["hysteresis"]:
        if (t[-1] - t[0]) / (rev.size + 1) >= SLOW_REVERSAL_INTERVAL_S:
            return ("hysteresis",)
    return ()
