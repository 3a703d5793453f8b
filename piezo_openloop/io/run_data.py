"""One recorded or simulated run as aligned numpy arrays.

A run is one actuator channel sampled on one time grid.  Every signal array has one entry
per ``time`` entry; a signal that was not recorded is ``None``, and a sample that is
missing from an otherwise recorded signal is NaN (counted in ``missing_samples``).

Time is kept to whole nanoseconds, the resolution of a ROS header stamp: the absolute
stamp of sample k is ``t0_ns + round(time[k] * 1e9)`` and ``time`` is canonicalised on
construction to ``offset_ns / 1e9`` (a change below 0.5 ns), so that run -> bag -> run
and run -> CSV -> run give back the same floats bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.signals import SIGNALS

NS_PER_S = 1_000_000_000
DEFAULT_CHANNEL = "actuator"


# |offset| must stay below 2**53 ns for time (float64 s) to hold whole nanoseconds.
_MAX_OFFSET_NS = 2**53


def seconds_to_ns(time_s: np.ndarray) -> np.ndarray:
    """Seconds (float) -> integer nanoseconds (int64), rounded to nearest."""
    return np.rint(np.asarray(time_s, dtype=float) * 1e9).astype(np.int64)


def ns_to_seconds(offset_ns: np.ndarray) -> np.ndarray:
    """Integer nanoseconds -> seconds (float64), correctly rounded (``ns / 1e9``)."""
    return np.asarray(offset_ns, dtype=np.int64) / 1e9


def estimate_sample_rate(time_s: np.ndarray) -> float:
    """Sample rate in Hz from the median sample spacing of ``time_s`` (s); 0.0 if < 2."""
    if len(time_s) < 2:
        return 0.0
    return float(NS_PER_S / np.median(np.diff(seconds_to_ns(time_s))))


@dataclass(eq=False)
class RunData:
    """One channel of a run, all arrays aligned on ``time``.

    Attributes:
        time: s since ``t0_ns``, strictly increasing (whole ns).
        reference, shaped_reference, creep_compensated_reference: m.
        voltage_command: V, output of the hysteresis inverse.
        drive_voltage: V, what reached the actuator (the lab CSV ``voltage`` column).
        displacement: m, measured or simulated.
        temperature: degC, optional.
        channel: actuator channel name (JointState ``name`` entry).
        sample_rate_hz: Hz; 0 or None means "estimate from ``time``".
        run_info: the RunInfo fields as a dict (``RunInfo.to_dict()``), may be empty.
        source: file the run was read from ("" when built in memory).
        t0_ns: absolute stamp (ns, ROS time) of ``time == 0``.
        missing_samples: signal -> number of grid stamps that signal had no sample for.
        duplicate_samples: signal -> number of repeated stamps dropped (first kept).
        end_of_run_samples: drive samples of the actuator driver's end-of-run ramp after
            the run's last sample (in the bag, left out of these arrays).
    """

    time: np.ndarray
    reference: np.ndarray | None = None
    shaped_reference: np.ndarray | None = None
    creep_compensated_reference: np.ndarray | None = None
    voltage_command: np.ndarray | None = None
    drive_voltage: np.ndarray | None = None
    displacement: np.ndarray | None = None
    temperature: np.ndarray | None = None
    channel: str = DEFAULT_CHANNEL
    sample_rate_hz: float | None = 0.0
    run_info: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    t0_ns: int = 0
    missing_samples: dict[str, int] = field(default_factory=dict)
    duplicate_samples: dict[str, int] = field(default_factory=dict)
    end_of_run_samples: int = 0

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=float)
        if time.ndim != 1:
            raise ValueError(f"RunData.time: expected a 1-D array, got shape {time.shape}")
        if not np.all(np.isfinite(time)):
            raise ValueError("RunData.time: contains NaN or inf")
        if time.size and np.max(np.abs(time)) * 1e9 >= _MAX_OFFSET_NS:
            raise ValueError(
                "RunData.time: values beyond 9.0e6 s lose nanosecond resolution; "
                "keep time relative to t0_ns"
            )
        offset_ns = seconds_to_ns(time)
        if offset_ns.size > 1 and np.any(np.diff(offset_ns) <= 0):
            k = int(np.flatnonzero(np.diff(offset_ns) <= 0)[0]) + 1
            raise ValueError(
                f"RunData.time: not strictly increasing at index {k} "
                f"(t={float(time[k])!r} s after {float(time[k - 1])!r} s)"
            )
        self.t0_ns = int(self.t0_ns)
        self.time = ns_to_seconds(offset_ns)
        for name in SIGNALS:
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != time.shape:
                raise ValueError(
                    f"RunData.{name}: shape {arr.shape} does not match time {time.shape}"
                )
            setattr(self, name, arr)
        if not isinstance(self.channel, str) or not self.channel:
            raise ValueError(f"RunData.channel: expected a non-empty string, got {self.channel!r}")
        if self.sample_rate_hz is None or self.sample_rate_hz == 0:
            self.sample_rate_hz = estimate_sample_rate(self.time)
        self.sample_rate_hz = float(self.sample_rate_hz)
        if not (np.isfinite(self.sample_rate_hz) and self.sample_rate_hz >= 0):
            raise ValueError(f"RunData.sample_rate_hz: invalid value {self.sample_rate_hz!r}")

    def __len__(self) -> int:
        return int(self.time.size)

    @property
    def stamp_ns(self) -> np.ndarray:
        """Absolute header stamps (int64 ns): ``t0_ns + round(time * 1e9)``."""
        return seconds_to_ns(self.time) + self.t0_ns

    @property
    def voltage(self) -> np.ndarray | None:
        """V at the actuator: ``drive_voltage``, else ``voltage_command``, else None."""
        return self.drive_voltage if self.drive_voltage is not None else self.voltage_command

    def signals(self) -> dict[str, np.ndarray]:
        """The recorded signals (not None), in chain order."""
        return {n: getattr(self, n) for n in SIGNALS if getattr(self, n) is not None}

    def select(self, index: np.ndarray | slice) -> RunData:
        """A new RunData with the samples ``index`` (boolean mask, indices or slice)."""
        picked = {n: a[index] for n, a in self.signals().items()}
        return RunData(
            time=self.time[index],
            **picked,
            channel=self.channel,
            sample_rate_hz=self.sample_rate_hz,
            run_info=dict(self.run_info),
            source=self.source,
            t0_ns=self.t0_ns,
        )

    def drop_missing(self, names: tuple[str, ...] | None = None) -> RunData:
        """Drop the samples where any of ``names`` (default: all recorded signals) is NaN."""
        names = tuple(self.signals()) if names is None else names
        keep = np.ones(len(self), dtype=bool)
        for name in names:
            value = getattr(self, name)
            if value is None:
                raise ValueError(f"drop_missing: signal '{name}' is not recorded in this run")
            keep &= ~np.isnan(value)
        return self.select(keep)

    def identical_to(self, other: RunData) -> bool:
        """True when both runs hold the same data bit for bit (``source`` and the
        missing/duplicate counts excluded)."""
        if (
            self.channel != other.channel
            or self.t0_ns != other.t0_ns
            or self.sample_rate_hz != other.sample_rate_hz
            or self.run_info != other.run_info
        ):
            return False
        for name in ("time", *SIGNALS):
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None):
                return False
            if a is not None and (a.shape != b.shape or a.tobytes() != b.tobytes()):
                return False
        return True


def is_bag_path(path: str | Path) -> bool:
    """True for a rosbag2 directory or a bare ``.mcap`` / ``.db3`` storage file."""
    path = Path(path)
    if path.is_dir():
        return True
    return path.suffix in (".mcap", ".db3")
