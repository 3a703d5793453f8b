"""The bimorph creep controller's calibration holds (docs/models.md s.3) on the preset."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.metrics import reversal_fraction
from piezo_openloop.workflows.experiments import closed_loop_hold_runs, hold_controller, hold_pid

FS = 100.0


def _reversal_fraction(u: np.ndarray) -> float:
    """Share of the drive's steps after 10 s that turn back."""
    return reversal_fraction(u[int(10 * FS) :])


@pytest.fixture(scope="module")
def holds():
    out = {}
    for name, ctrl in (("pid", hold_pid), ("slowing", hold_controller)):
        (run,) = closed_loop_hold_runs((30e-6,), hold_s=60.0, sample_rate_hz=FS, controller=ctrl)
        out[name] = (run.drive_voltage, run.displacement)
    return out


def test_both_loops_hold_the_displacement(holds):
    for u, y in holds.values():
        assert np.max(np.abs(y[int(1 * FS) :] - 30e-6)) < 0.2e-6
        assert np.all((u >= -30.0) & (u <= 150.0))


def test_the_slowing_loop_gives_a_smooth_hold_voltage_the_pid_does_not(holds):
    # the PID turns on about every other sample (57 %: sensor noise through its gains) ...
    assert _reversal_fraction(holds["pid"][0]) > 0.3
    # ... the slowing loop's voltage falls almost monotonically, as creep asks
    assert _reversal_fraction(holds["slowing"][0]) < 0.05
    u = holds["slowing"][0]
    assert u[int(59 * FS)] < u[int(10 * FS)] < u[int(1 * FS)]


def test_hold_runs_record_reference_voltage_and_displacement():
    runs = closed_loop_hold_runs((12e-6, 24e-6), hold_s=2.0, sample_rate_hz=FS)
    assert [r.source for r in runs] == ["hold 12 um", "hold 24 um"]
    for r, d in zip(runs, (12e-6, 24e-6), strict=True):
        assert r.time.size == int(2 * FS) and np.all(r.reference == d)
        assert abs(np.mean(r.displacement[-50:]) - d) < 0.2e-6
    assert runs[1].t0_ns > runs[0].t0_ns
