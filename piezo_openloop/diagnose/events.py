"""Events (steps, jumps) of the drive as units of validation, and the windows of an effect.

A local effect (ringing after a step, creep in a hold) lives after the events of the
drive.  Contiguous equal blocks can put all of it in the training part (one jump in a
long record), so the split follows the events (issue 17):

- several steps (>= ``MIN_EVENTS``): each step and its hold up to the next step is one
  unit, cut in two halves; the early halves (the response to the step: ringing, the
  fast part of creep) alternate between training and held-out (leave events out),
  and the late half of a unit goes to the other set than its early half, so that
  every level of the drive is seen by both sets (a level-dependent error of the
  static model is not extrapolated from other levels);
- a single step or jump: its window is split in interleaved octaves of time since the
  step, [0, 2), [2, 4), [4, 8), ... samples, even octaves train, odd ones held out, so
  an effect fitted on the first cycles of the event must predict its later cycles
  and its decay (the part before the step is split into blocks as below);
- no step: ``n_blocks`` contiguous blocks, the odd ones held out.

A step is a jump of the drive larger than 10 x the median increment and 2 % of the
drive range within one sample (a staircase, a voltage jump), s in seconds.
"""

from __future__ import annotations

import itertools

import numpy as np

from piezo_openloop.diagnose.residual import rms, window_edges

MIN_EVENTS = 3  # steps needed for leave-events-out
STEP_RANGE_FRACTION = 0.02  # a step moves the drive at least this fraction of its range


def find_steps(v: np.ndarray) -> np.ndarray:
    """Indices of the first sample at each new level of ``v`` (V); merged within 3 samples."""
    v = np.asarray(v, dtype=float)
    if v.size < 3 or np.ptp(v) == 0:
        return np.empty(0, dtype=int)
    dv = np.abs(np.diff(v))
    big = dv > max(10.0 * float(np.median(dv)), STEP_RANGE_FRACTION * float(np.ptp(v)))
    idx = np.flatnonzero(big) + 1
    if idx.size == 0:
        return idx
    keep = np.concatenate([[True], np.diff(idx) > 3])
    return idx[keep]


def _blocks(n: int, n_blocks: int, lo: int = 0) -> np.ndarray:
    hold = np.zeros(n, dtype=bool)
    for i, (a, b) in enumerate(itertools.pairwise(window_edges(n - lo, n_blocks))):
        if i % 2 == 1:
            hold[lo + a : lo + b] = True
    return hold


def event_units(n: int, steps: np.ndarray) -> np.ndarray:
    """Unit label per sample: 0 before the first step, i + 1 from step i on."""
    units = np.zeros(n, dtype=int)
    for i, s in enumerate(steps):
        units[s:] = i + 1
    return units


def validation_masks(v: np.ndarray, n_blocks: int, steps: np.ndarray | None = None):
    """(train, holdout, scheme, units): boolean masks over the samples of drive ``v``
    (V); scheme is ``events``, ``single_event`` or ``blocks`` (module docstring); units
    the event unit of each sample (:func:`event_units`), None for ``blocks``.  ``steps``:
    the event indices (default :func:`find_steps` of v; :func:`.local.find_events` adds
    smeared edges and the output's fast changes)."""
    n = int(np.asarray(v).size)
    steps = find_steps(v) if steps is None else np.asarray(steps, dtype=int)
    units = event_units(n, steps) if steps.size else None
    if steps.size >= MIN_EVENTS:
        hold = np.zeros(n, dtype=bool)
        bounds = np.concatenate([steps, [n]])
        for i, (a, b) in enumerate(itertools.pairwise(bounds)):
            mid = (a + b) // 2
            hold[a:mid] = i % 2 == 1
            hold[mid:b] = i % 2 == 0
        # the rest before the first step: blocks of its own
        if steps[0] > 1:
            hold[: steps[0]] = _blocks(int(steps[0]), 2)
        return ~hold, hold, "events", units
    if steps.size >= 1:
        k = int(steps[0])
        end = int(steps[1]) if steps.size > 1 else n
        hold = np.zeros(n, dtype=bool)
        if k > 4:
            hold[:k] = _blocks(k, max(2, n_blocks // 2))
        age = np.arange(end - k)
        octave = np.floor(np.log2(age + 2.0)).astype(int)  # 0,1 -> 1; 2..5 -> 2; ...
        hold[k:end] = octave % 2 == 0
        if end < n:
            hold[end:] = _blocks(n - end, 2)
        return ~hold, hold, "single_event", units
    hold = _blocks(n, n_blocks)
    return ~hold, hold, "blocks", None


def where_windows(
    t: np.ndarray, v: np.ndarray, change: np.ndarray, count: int
) -> list[dict[str, float]]:
    """Windows (s) where an effect's contribution ``change`` (m) matters.

    With steps: per step unit, from the step to where |change| last exceeds 10 % of its
    peak in that unit, for the units whose RMS is at least half the largest unit RMS
    (a ringing: the ring-down after each step).  Without: ``count`` equal windows, those
    of at least half the largest RMS, runs of them merged.
    """
    change = np.asarray(change, dtype=float)
    steps = find_steps(v)
    out: list[dict[str, float]] = []
    if steps.size:
        bounds = np.concatenate([steps, [change.size]])
        units = list(itertools.pairwise(bounds))
        w = np.array([rms(change[a:b]) for a, b in units])
        if not np.any(w > 0):
            return []
        for (a, b), wi in zip(units, w, strict=True):
            if wi < 0.5 * w.max():
                continue
            mag = np.abs(change[a:b] - change[b - 1])  # about the level it settles to
            if not np.any(mag > 0):
                mag = np.abs(change[a:b])
            last = int(np.flatnonzero(mag >= 0.1 * mag.max())[-1])
            out.append({"t_start": float(t[a]), "t_end": float(t[min(a + last + 1, b - 1)])})
        return out
    e = window_edges(change.size, count)
    w = np.array([rms(change[a:b]) for a, b in itertools.pairwise(e)])
    if not np.any(w > 0):
        return []
    on = w >= 0.5 * w.max()
    i = 0
    while i < on.size:
        if on[i]:
            j = i
            while j + 1 < on.size and on[j + 1]:
                j += 1
            out.append({"t_start": float(t[e[i]]), "t_end": float(t[e[j + 1] - 1])})
            i = j + 1
        else:
            i += 1
    return out


__all__ = ["event_units", "find_steps", "validation_masks", "where_windows"]
