"""Metrics of docs/models.md s.6, each against a hand-computed value."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.metrics import (
    branch_directions,
    branch_error_ranges,
    creep_drift,
    error_percent_of_stroke,
    error_range,
    fit_percent,
    harmonic_response,
    overshoot_percent,
    resonance_peak_db,
    reversal_fraction,
    settling_time,
)


def test_fit_percent_hand_value():
    # ||y - y_hat|| = 1, ||y - mean|| = sqrt(2)
    assert fit_percent([1.0, 2.0, 3.0], [1.0, 2.0, 4.0]) == pytest.approx(
        100 * (1 - 1 / np.sqrt(2))
    )
    assert fit_percent([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 100.0
    assert fit_percent([1.0, 2.0, 3.0], [2.0, 2.0, 2.0]) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="y"):
        fit_percent([1.0, 1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="y_hat"):
        fit_percent([1.0, 2.0], [1.0])


def test_error_range_and_percent_of_stroke():
    y_ref = np.array([0.0, 5e-6, 10e-6, 5e-6])
    y = y_ref + np.array([1e-7, -2e-7, 3e-7, 0.0])
    lo, hi = error_range(y, y_ref)
    assert lo == pytest.approx(-2e-7)
    assert hi == pytest.approx(3e-7)
    plo, phi = error_percent_of_stroke(y, y_ref)  # stroke 10 um
    assert plo == pytest.approx(-2.0)
    assert phi == pytest.approx(3.0)
    assert error_percent_of_stroke(y, y_ref, stroke=20e-6)[1] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="stroke"):
        error_percent_of_stroke(y, y_ref, stroke=0.0)


def test_branch_error_ranges_hand_example():
    x = [0.0, 1.0, 2.0, 2.0, 1.0, 0.0, 0.0, 1.0]
    err = [0.1, 0.2, 0.3, 0.4, -0.1, -0.2, -0.3, 0.5]
    assert list(branch_directions(x)) == [1, 1, 1, 1, -1, -1, -1, 1]
    out = branch_error_ranges(x, err)
    assert out["rising"] == pytest.approx((0.1, 0.5))
    assert out["falling"] == pytest.approx((-0.3, -0.1))


def test_branch_error_ranges_empty_branch_is_nan():
    out = branch_error_ranges([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    assert np.isnan(out["falling"][0])
    assert out["rising"] == (0.0, 2.0)


def test_overshoot_percent_hand_value():
    t = np.arange(10.0)
    y = np.array([0, 0, 1.5, 0.8, 1.1, 1, 1, 1, 1, 1], dtype=float)
    # initial 0 (mean before t_step = 2), final 1, peak 1.5
    assert overshoot_percent(t, y, t_step=2.0, final=1.0) == pytest.approx(50.0)
    # falling step: from 1 to 0 with undershoot to -0.25 -> 25 %
    yf = np.array([1, 1, -0.25, 0.1, 0, 0, 0, 0, 0, 0], dtype=float)
    assert overshoot_percent(t, yf, t_step=2.0) == pytest.approx(25.0)


def test_settling_time_hand_value():
    t = np.arange(10.0) * 0.1
    y = np.array([0, 0, 1.5, 0.8, 1.03, 1.01, 1, 1, 1, 1], dtype=float)
    # band 2 %: last sample outside is t = 0.4 (1.03), settled from t = 0.5 -> 0.3 s after 0.2
    assert settling_time(t, y, band=0.02, t_step=0.2, final=1.0) == pytest.approx(0.3)
    assert settling_time(t, y, band=0.05, t_step=0.2, final=1.0) == pytest.approx(0.2)
    assert settling_time(t, y, band=0.6, t_step=0.2, final=1.0) == 0.0


def test_creep_drift_hand_value():
    t = np.linspace(0, 100, 1001)
    y = 2e-6 + 1e-8 * t  # 0.01 um/s drift
    # from t_step + t0 = 10.05 to the end (100): 89.95 s * 1e-8
    assert creep_drift(t, y, t_step=10.0) == pytest.approx(89.95e-8)
    assert creep_drift(t, y, 10.0, t0=0.0, t_end=60.0, window=2.0) == pytest.approx(50e-8)
    with pytest.raises(ValueError, match="t_end"):
        creep_drift(t, y, t_step=10.0, t_end=200.0)


def test_resonance_peak_db():
    assert resonance_peak_db([1, 2, 3], [1.0, 10.0, 0.5], 1.0) == pytest.approx(20.0)
    assert resonance_peak_db([1, 2], [2e-6, 2e-6], 1e-6) == pytest.approx(20 * np.log10(2))
    with pytest.raises(ValueError, match="static_gain"):
        resonance_peak_db([1], [1.0], 0.0)


def test_harmonic_response_stepped_sine():
    fs, dwell = 2000.0, 1.0
    freqs = np.array([5.0, 50.0])
    gains = np.array([3.0, 0.5])
    phases = np.array([0.5, -2.0])
    t = np.arange(0, 2 * dwell, 1 / fs)
    seg = (t >= dwell).astype(int)
    w = 2 * np.pi * freqs[seg] * t
    u = np.sin(w)
    y = 1e-3 + gains[seg] * np.sin(w + phases[seg])
    g, p = harmonic_response(t, u, y, freqs)
    assert g == pytest.approx(gains, rel=1e-6)
    assert p == pytest.approx(phases, abs=1e-6)
    with pytest.raises(ValueError, match="segments"):
        harmonic_response(t, u, y, freqs, segments=[(0.0, 1.0)])


def test_reversal_fraction_hand_values():
    # steps +1, +1, -1, (0 skipped), +1: turns at 2 of the 3 pairs of nonzero steps
    assert reversal_fraction([0.0, 1.0, 2.0, 1.0, 1.0, 2.0]) == pytest.approx(2 / 3)
    assert reversal_fraction(np.linspace(3.0, 1.0, 50)) == 0.0
    assert reversal_fraction([0.0, 1.0, 0.0, 1.0, 0.0]) == 1.0
    assert np.isnan(reversal_fraction([1.0, 1.0, 2.0]))


def test_residual_vibration_amplitude_is_the_envelope_after_t_from():
    """A damped 500 Hz ring of 2 um on a creeping settled value: the fit returns its
    envelope at t_from; without the ring, about zero (the noise's standard error)."""
    from piezo_openloop.core.metrics import residual_vibration_amplitude

    wn, zeta, fs = 2 * np.pi * 500.0, 0.025, 10000.0
    t = np.arange(0, 0.05, 1 / fs)
    wd = wn * np.sqrt(1 - zeta**2)
    ring = 2e-6 * np.exp(-zeta * wn * t) * np.sin(wd * t + 0.4)
    settled = 30e-6 + 1e-5 * t
    noise = 2e-9 * np.random.default_rng(1).standard_normal(t.size)
    t_from = 0.01
    amp, se = residual_vibration_amplitude(t, settled + ring + noise, t_from, wn, zeta)
    assert amp == pytest.approx(2e-6 * np.exp(-zeta * wn * t_from), rel=1e-3)
    assert 0 < se < 1e-8
    flat, _ = residual_vibration_amplitude(t, settled + noise, t_from, wn, zeta)
    assert flat < 1e-8
    with pytest.raises(ValueError, match="fewer than 8 samples"):
        residual_vibration_amplitude(t, settled, 0.0499, wn, zeta)
