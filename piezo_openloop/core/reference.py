"""Reference trajectories (m) for the experiments: step, staircase, triangle, sine,
multisine, chirp, piecewise_linear and hold.  Pure functions of the sample times, so that
the node and the offline simulator produce bit-identical samples for the same scenario.

Every scenario is a mapping (a ROS 2 parameter subtree ``scenario.*``)::

    type: triangle          # step | staircase | triangle | sine | multisine | chirp |
                            # piecewise_linear | hold
    duration_s: 20.0        # length of the run (s)
    amplitude_m: 60.0e-6    # peak excursion above offset_m (m)
    offset_m: 0.0           # value before the excitation starts (m)
    frequency_hz: 0.1       # triangle, sine
    start_time_s: 0.0       # excitation starts here; offset_m before
    levels_m: [...]         # staircase: successive levels (m), dwell_s each;
    dwell_s: 1.0            #   piecewise_linear: the levels at times_s
    times_s: [...]          # piecewise_linear: times (s, from start_time_s, increasing);
                            #   linear in between, the last level held after
    frequencies_hz: [...]   # multisine: one component per entry, equal amplitudes
    f_start_hz / f_end_hz   # chirp: logarithmic sweep
    file: run.csv           # csv: plays a CSV with a ``time`` column (s) and ``column``,
    column: reference       #   linearly interpolated at the run's sample times (first /
    scale: 1.0              #   last value outside), times ``scale``; the run lasts the
                            #   file (its last time + one file sample period)

A drive in V plays through the graph or ``simulate`` with every stage bypassed: the
bypassed hysteresis inverse outputs V = y_r / k_static, so ``column: voltage`` with
``scale`` = k_static (m/V, ``static_gain_m_per_v`` of the model) reaches the driver as
the CSV's voltage (a planned calibration drive or ``feedforward`` output).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from functools import lru_cache
from typing import Any

import numpy as np

SCENARIO_TYPES = (
    "step",
    "staircase",
    "triangle",
    "sine",
    "multisine",
    "chirp",
    "piecewise_linear",
    "hold",
    "csv",
)

SCENARIO_DEFAULTS: dict[str, Any] = {
    "type": "step",
    "duration_s": 2.0,
    "amplitude_m": 30.0e-6,
    "offset_m": 0.0,
    "frequency_hz": 1.0,
    "start_time_s": 0.1,
    "levels_m": [10.0e-6, 20.0e-6, 30.0e-6],
    "dwell_s": 1.0,
    "times_s": [0.0, 1.0, 2.0],
    "frequencies_hz": [1.0, 3.0, 7.0],
    "f_start_hz": 1.0,
    "f_end_hz": 100.0,
    "file": "",
    "column": "reference",
    "scale": 1.0,
}


def scenario_with_defaults(scenario: Mapping[str, Any]) -> dict[str, Any]:
    """Fill in defaults and validate a scenario mapping; ValueError names the field."""
    s = dict(SCENARIO_DEFAULTS)
    unknown = set(scenario) - set(SCENARIO_DEFAULTS)
    if unknown:
        raise ValueError(f"scenario: unknown field(s) {sorted(unknown)}")
    s.update(scenario)
    if s["type"] not in SCENARIO_TYPES:
        raise ValueError(f"scenario.type: '{s['type']}' is not one of {', '.join(SCENARIO_TYPES)}")
    for key in ("duration_s", "dwell_s"):
        if not float(s[key]) > 0.0:
            raise ValueError(f"scenario.{key}: must be > 0, got {s[key]}")
    for key in ("frequency_hz", "f_start_hz", "f_end_hz"):
        if not float(s[key]) > 0.0:
            raise ValueError(f"scenario.{key}: must be > 0, got {s[key]}")
    if float(s["start_time_s"]) < 0.0:
        raise ValueError(f"scenario.start_time_s: must be >= 0, got {s['start_time_s']}")
    if s["type"] == "staircase" and len(s["levels_m"]) == 0:
        raise ValueError("scenario.levels_m: a staircase needs at least one level")
    if s["type"] == "piecewise_linear":
        times = np.asarray(s["times_s"], dtype=float)
        if times.size == 0 or times.size != len(s["levels_m"]):
            raise ValueError(
                "scenario.times_s: a piecewise_linear scenario needs one time per level "
                f"({len(s['levels_m'])} levels, {times.size} times)"
            )
        if times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
            raise ValueError("scenario.times_s: must be >= 0 and strictly increasing")
    if s["type"] == "csv":
        if not str(s["file"]):
            raise ValueError("scenario.file: a csv scenario needs the CSV file to play")
        times, _ = csv_samples(str(s["file"]), str(s["column"]))
        step = float(np.median(np.diff(times))) if times.size > 1 else 0.0
        s["duration_s"] = float(times[-1] + step)
    if s["type"] == "multisine" and len(s["frequencies_hz"]) == 0:
        raise ValueError("scenario.frequencies_hz: a multisine needs at least one frequency")
    return s


def sample_count(scenario: Mapping[str, Any], sample_rate_hz: float) -> int:
    """Number of samples of a scenario: round(duration * fs)."""
    s = scenario_with_defaults(scenario)
    return round(float(s["duration_s"]) * float(sample_rate_hz))


def sample_times(n: int, sample_rate_hz: float, t_start: float = 0.0, first: int = 0) -> np.ndarray:
    """t_k = t_start + k / fs (s), k = first..first+n-1: the stamps of docs/interfaces.md.
    A slice of the run (``first`` > 0) has exactly the values of the whole run's array."""
    return t_start + np.arange(first, first + n, dtype=float) / float(sample_rate_hz)


#: samples per chunk of :func:`reference_chunks` (and of the offline chain): 16 kB per
#: signal, about 15 ms of CPU for the default chain and plant (7 us a sample), so a
#: stop signal is answered within a chunk even on a loaded machine
CHUNK_SAMPLES = 2048


def reference_chunks(
    scenario: Mapping[str, Any], sample_rate_hz: float, chunk: int = CHUNK_SAMPLES
) -> Iterator[tuple[int, np.ndarray]]:
    """The reference (m) of a scenario as it streams: (first sample index k0, values of
    samples k0 .. k0 + len - 1), ``chunk`` samples at a time (the last one shorter).
    Memory does not grow with the duration; the values equal
    ``reference_signal(scenario, sample_times(n, fs))`` sample for sample."""
    if chunk < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")
    s = scenario_with_defaults(scenario)
    fs = float(sample_rate_hz)
    n = round(float(s["duration_s"]) * fs)
    for k0 in range(0, n, chunk):
        m = min(chunk, n - k0)
        yield k0, reference_signal(s, sample_times(m, fs, first=k0))


def check_rate_and_events(scenario: Mapping[str, Any], sample_rate_hz: float) -> None:
    """ValueError (one line, naming the field) for a scenario the run cannot play as
    written: content above half the sample rate (it would alias: a sine, triangle,
    multisine component or chirp end above fs/2), or an event outside the run (the
    excitation start, a staircase level or a piecewise-linear time after its end)."""
    s = scenario_with_defaults(scenario)
    fs = float(sample_rate_hz)
    kind = s["type"]
    nyquist = fs / 2.0
    freqs = {
        "sine": ("frequency_hz",),
        "triangle": ("frequency_hz",),
        "multisine": ("frequencies_hz",),
        "chirp": ("f_start_hz", "f_end_hz"),
    }.get(kind, ())
    for key in freqs:
        for f in np.atleast_1d(np.asarray(s[key], dtype=float)):
            if f > nyquist:
                raise ValueError(
                    f"scenario.{key}: {f:g} Hz is above half the sample rate "
                    f"(fs/2 = {nyquist:g} Hz at {fs:g} Hz): it would alias"
                )
    if kind in ("hold", "csv"):
        return
    duration = float(s["duration_s"])
    n = round(duration * fs)
    start = float(s["start_time_s"])
    # the last sample's time from the start, computed as reference_signal computes it
    tau_last = float(sample_times(1, fs, first=max(n - 1, 0))[0]) - start
    where = f"after the end of the run (duration_s = {duration:g} s, last sample at " + (
        f"{max(n - 1, 0) / fs:g} s)"
    )
    if tau_last < 0.0:
        raise ValueError(f"scenario.start_time_s: {start:g} s is {where}")
    if kind == "staircase":
        reached = int(np.floor(tau_last / float(s["dwell_s"]))) + 1
        if reached < len(s["levels_m"]):
            at = start + reached * float(s["dwell_s"])
            raise ValueError(
                f"scenario.levels_m: level {reached + 1} of {len(s['levels_m'])} starts at "
                f"{at:g} s, {where}"
            )
    if kind == "piecewise_linear":
        late = [t for t in s["times_s"] if start + float(t) > duration]
        if late:
            raise ValueError(
                f"scenario.times_s: {start + float(late[0]):g} s (start_time_s + "
                f"{float(late[0]):g} s) is {where}"
            )


def reference_signal(scenario: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """Reference (m) of ``scenario`` at run times ``t`` (s, from the start of the run)."""
    s = scenario_with_defaults(scenario)
    t = np.asarray(t, dtype=float)
    amp = float(s["amplitude_m"])
    off = float(s["offset_m"])
    tau = t - float(s["start_time_s"])
    on = tau >= 0.0
    kind = s["type"]
    if kind == "csv":
        times, values = csv_samples(str(s["file"]), str(s["column"]))
        return float(s["scale"]) * np.interp(t, times, values)
    if kind == "hold":
        y = np.full_like(t, off)
    elif kind == "step":
        y = np.where(on, off + amp, off)
    elif kind == "staircase":
        levels = np.asarray(s["levels_m"], dtype=float)
        idx = np.clip(np.floor(tau / float(s["dwell_s"])).astype(int), 0, levels.size - 1)
        y = np.where(on, levels[idx], off)
    elif kind == "triangle":
        # 0 -> amp -> 0 over one period: the unipolar triangle of the bimorph paper.
        phase = np.mod(tau * float(s["frequency_hz"]), 1.0)
        y = np.where(on, off + amp * (1.0 - np.abs(2.0 * phase - 1.0)), off)
    elif kind == "sine":
        # Starts at the offset with zero slope: off + amp/2 (1 - cos), peak = off + amp.
        w = 2.0 * np.pi * float(s["frequency_hz"])
        y = np.where(on, off + 0.5 * amp * (1.0 - np.cos(w * tau)), off)
    elif kind == "piecewise_linear":
        times = np.asarray(s["times_s"], dtype=float)
        levels = np.asarray(s["levels_m"], dtype=float)
        y = np.where(on, np.interp(tau, times, levels), off)
    elif kind == "multisine":
        freqs = np.asarray(s["frequencies_hz"], dtype=float)
        comp = np.sin(2.0 * np.pi * np.outer(np.where(on, tau, 0.0), freqs)).sum(axis=1)
        y = np.where(on, off + amp * comp / freqs.size, off)
    else:  # chirp: logarithmic sweep over the excitation time, amplitude amp/2 about mid
        f0, f1 = float(s["f_start_hz"]), float(s["f_end_hz"])
        span = max(float(s["duration_s"]) - float(s["start_time_s"]), 1e-12)
        k = np.log(f1 / f0) / span
        phase = 2.0 * np.pi * f0 * (np.expm1(k * np.where(on, tau, 0.0)) / k)
        y = np.where(on, off + 0.5 * amp * (1.0 - np.cos(phase)), off)
    return y


@lru_cache(maxsize=8)
def _read_csv(path: str, mtime_ns: int) -> tuple[list[str], np.ndarray]:
    del mtime_ns  # part of the cache key only
    with open(path, encoding="utf-8") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 2:
        raise ValueError(f"scenario.file {path}: needs a header row and at least one sample")
    names = [n.strip() for n in lines[0].split(",")]
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return names, data


def csv_samples(path: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(time s from the first sample, ``column``) of a CSV with a ``time`` column."""
    try:
        names, data = _read_csv(path, os.stat(path).st_mtime_ns)
    except OSError as exc:
        raise ValueError(f"scenario.file {path}: cannot read ({exc.strerror})") from None
    for need in ("time", column):
        if need not in names:
            raise ValueError(f"scenario.file {path}: no column '{need}' (has {names})")
    t = data[:, names.index("time")]
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError(f"scenario.file {path}: time must increase")
    return t - t[0], data[:, names.index(column)]


def stamp_offsets_ns(n: int, sample_rate_hz: float, first: int = 0) -> np.ndarray:
    """Integer ns offsets of samples first..first+n-1 from t_start: floor(k * 1e9 / fs),
    exact for integer rates (the node and the offline simulator stamp samples with this)."""
    k = np.arange(first, first + n, dtype=np.int64)
    fs = float(sample_rate_hz)
    if fs.is_integer():
        return k * 1_000_000_000 // int(fs)
    return np.floor(k * (1e9 / fs)).astype(np.int64)
