"""PI identification: least squares with monotone bounds, threshold partition, n selection."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    PrandtlIshlinskii,
    extract_loading_curve,
    fit_percent,
    identify_pi,
    partition_thresholds,
    select_operator_count,
    uniform_thresholds,
)

TS = 2e-3  # s


def _triangles(peaks=(90.0, 60.0, 30.0), period=10.0):
    """0 -> peak -> 0 triangular waves (V), one period each (bimorph paper protocol)."""
    t = np.arange(0.0, period, TS)
    tri = 1.0 - np.abs(2.0 * t / period - 1.0)
    return np.concatenate([p * tri for p in peaks])


def test_fit_percent_definition():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(4, y.mean())) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="y_hat"):
        fit_percent(y, y[:2])


def test_uniform_thresholds_and_errors():
    np.testing.assert_allclose(uniform_thresholds(90.0, 3), [0.0, 30.0, 60.0])
    with pytest.raises(ValueError, match="x_max"):
        uniform_thresholds(0.0, 3)
    with pytest.raises(ValueError, match="n"):
        uniform_thresholds(1.0, 0)


def test_identify_pi_recovers_a_known_model():
    r = uniform_thresholds(90.0, 6)
    true = PrandtlIshlinskii(r, [0.8e-6, 0.3e-6, 0.2e-6, -0.05e-6, 0.1e-6, 0.05e-6], offset=2e-6)
    x = _triangles()
    y = true.process(x)
    model, fit = identify_pi(x, y, r)
    assert fit > 99.999
    np.testing.assert_allclose(model.weights, true.weights, rtol=1e-6, atol=1e-12)
    assert model.offset == pytest.approx(2e-6, rel=1e-6)


def test_identify_pi_keeps_cumulative_weights_above_min_slope():
    # falling-slope data would want a negative W on the last segment
    x = _triangles((90.0,))
    y = 1e-6 * np.minimum(x, 60.0 - 0.5 * (x - 60.0) * (x > 60))
    r = uniform_thresholds(90.0, 6)
    model, _ = identify_pi(x, y, r, min_slope=1e-9)
    assert np.all(model.cumulative_weights >= 1e-9 * (1 - 1e-9))
    model.inverse()  # must not raise


def test_identify_pi_without_offset_and_bad_input():
    r = uniform_thresholds(30.0, 3)
    true = PrandtlIshlinskii(r, [1.0, 0.5, 0.25])
    x = _triangles((30.0,))
    model, fit = identify_pi(x, true.process(x), r, offset=False)
    assert model.offset == 0.0 and fit > 99.999
    with pytest.raises(ValueError, match="x and y"):
        identify_pi(x, x[:-1], r)


def test_partition_thresholds_follow_the_slope_sum():
    # loading curve y = x^2 on [0, 1]: slope 2x, running slope sum ~ x^2, so
    # thresholds where x^2 = j/n  ->  r_j = sqrt(j/n)
    x = np.linspace(0.0, 1.0, 10001)
    r = partition_thresholds(x, x**2, 4, poly_degree=2)
    np.testing.assert_allclose(r, np.sqrt(np.arange(4) / 4), atol=2e-3)
    assert r[0] == 0.0 and np.all(np.diff(r) > 0)
    with pytest.raises(ValueError, match="increase"):
        partition_thresholds(x, -x, 3)
    with pytest.raises(ValueError, match="poly_degree"):
        partition_thresholds(x[:3], x[:3], 2, poly_degree=3)


def test_extract_loading_curve_stops_at_first_peak():
    x = _triangles((90.0, 60.0))
    y = 2.0 * x
    xl, yl = extract_loading_curve(x, y)
    assert xl[-1] == pytest.approx(90.0, abs=0.1) and np.all(np.diff(xl) >= 0)
    np.testing.assert_array_equal(yl, 2.0 * xl)


def test_select_operator_count_finds_where_error_stops_improving():
    r_true = uniform_thresholds(90.0, 5)
    true = PrandtlIshlinskii(r_true, [0.6e-6, 0.4e-6, 0.3e-6, 0.2e-6, 0.1e-6])
    x = _triangles()
    rng = np.random.default_rng(0)
    y = true.process(x) + rng.normal(0.0, 0.2e-6, x.size)
    n, errors = select_operator_count(x, y, range(2, 9), method="uniform")
    assert sorted(errors) == list(range(2, 9))
    assert n == 5
    assert errors[2] > 3 * errors[5]
    n_p, errors_p = select_operator_count(x, y, range(2, 9), method="partition")
    assert 2 < n_p <= 8 and errors_p[n_p] < errors_p[2]
    with pytest.raises(ValueError, match="method"):
        select_operator_count(x, y, [2], method="nope")
