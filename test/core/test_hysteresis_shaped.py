"""Shaped PI (play operators through nondecreasing shape functions): model, exact inverse,
fit over records, and why it beats the modified PI on a Bouc-Wen loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    HysteresisCompensator,
    PrandtlIshlinskii,
    ShapedPrandtlIshlinskii,
    hysteresis_from_params,
    scale_hysteresis,
    uniform_thresholds,
)
from piezo_openloop.identify.hysteresis_fit import (
    fit_modified_pi_records,
    fit_shaped_pi_records,
    simulate_records,
)
from piezo_openloop.plant.hysteresis import BoucWenHysteresis


def _model(k: int = 5) -> ShapedPrandtlIshlinskii:
    r = np.array([0.0, 4.0, 10.0, 20.0])
    knots = np.array([np.linspace(-30.0 - ri, 90.0 - ri, k) for ri in r])
    rng = np.random.default_rng(3)
    slopes = rng.uniform(0.05, 1.0, size=(r.size, k - 1)) * 1e-6
    slopes[2, -1] = 0.0  # a flat segment is allowed off operator 0
    return ShapedPrandtlIshlinskii(r, knots, slopes, offset=2e-6)


def _wander(n: int = 3000, seed: int = 5) -> np.ndarray:
    t = np.linspace(0.0, 30.0, n)
    rng = np.random.default_rng(seed)
    return 40 * np.sin(0.7 * t) * np.cos(0.23 * t) + 25 + rng.normal(0, 2, n).cumsum() * 0.1


def test_linear_shapes_are_the_pi_model():
    r = np.array([0.0, 5.0, 15.0])
    w = np.array([0.8e-6, 0.3e-6, 0.1e-6])
    knots = np.array([[-10.0, 100.0]] * 3)
    shaped = ShapedPrandtlIshlinskii(r, knots, w[:, None], offset=1e-6)
    pi = PrandtlIshlinskii(r, w, offset=1e-6 + float(np.sum(w * 10.0)))
    x = _wander()
    np.testing.assert_allclose(shaped.process(x), pi.process(x), rtol=0, atol=1e-18)


def test_step_and_process_agree_bit_for_bit_and_carry_state():
    m = _model()
    x = _wander()
    y = m.process(x)
    m.reset()
    assert np.array_equal(y, np.array([m.step(v) for v in x]))
    m.reset()
    half = np.concatenate([m.process(x[:1234]), m.process(x[1234:])])
    assert np.array_equal(half, y)


@pytest.mark.parametrize("k", [2, 5, 9])
def test_inverse_is_exact_along_any_history(k):
    m = _model(k)
    x = _wander(seed=k)
    y = m.process(x)
    m.reset()
    inv = m.inverse()
    x_back = inv.process(y)
    m.reset()
    np.testing.assert_allclose(m.process(x_back), y, rtol=0, atol=1e-15)
    # the model is strictly increasing along every branch: the input itself comes back
    np.testing.assert_allclose(x_back, x, atol=1e-7)
    # step and process of the inverse agree
    inv.reset()
    assert np.array_equal(np.array([inv.step(v) for v in y]), x_back)


def test_inverse_reaches_targets_beyond_the_knots_and_passes_nan():
    m = _model()
    inv = m.inverse()
    for target in (150e-6, -60e-6, 10e-6):
        x = inv.step(target)
        probe = ShapedPrandtlIshlinskii.from_params(m.to_params())
        probe._z = list(inv._z)
        assert probe.output() == pytest.approx(target, abs=1e-15)
        assert math.isfinite(x)
    before = list(inv._z)
    assert math.isnan(inv.step(float("nan")))
    assert inv._z == before


def test_not_bound_to_masing_rule():
    """A PI loop's falling branch is the doubled loading curve turned over; here not."""
    r = np.array([0.0, 10.0, 20.0, 30.0])
    knots = np.array([np.linspace(-40.0, 100.0, 8)] * 4)
    slopes = np.ones((4, 7)) * 0.2e-6
    slopes[1:, 4:] = 1.5e-6  # operators steepen high up: rising and falling differ
    m = ShapedPrandtlIshlinskii(r, knots, slopes)
    up = np.linspace(0.0, 80.0, 801)
    y_up = m.process(up)
    y_down = m.process(up[::-1])
    loading = y_up - y_up[0]
    masing = y_up[-1] - 2 * np.interp((up[-1] - up[::-1]) / 2, up, loading)
    assert np.max(np.abs(y_down - masing)) > 0.05 * np.ptp(y_up)


def test_params_are_flat_and_round_trip_through_the_compensator():
    m = _model()
    p = m.to_params()
    assert p["type"] == "shaped_pi"
    assert all(isinstance(v, float) for key in ("knots", "slopes") for v in p[key])
    back = hysteresis_from_params(p)
    x = _wander()
    assert np.array_equal(back.process(x), m.process(x))
    comp = HysteresisCompensator.from_params(p)
    m.reset()
    y = m.process(x)
    m.reset()
    np.testing.assert_allclose(m.process(comp.process(y)), y, atol=1e-15)
    scaled = hysteresis_from_params(scale_hysteresis(p, 1.5))
    m.reset()
    np.testing.assert_allclose(scaled.process(x), 1.5 * m.process(x), rtol=1e-12)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"knots": [[0.0, 0.0, 1.0]] * 4}, "strictly increasing"),
        ({"slopes": [[1.0, -1.0]] * 4}, ">= 0"),
        ({"slopes": [[0.0, 1.0]] + [[1.0, 1.0]] * 3}, "operator 0"),
        ({"knots": [0.0, 1.0, 2.0]}, "K >= 2 knots per operator"),
        ({"slopes": [1.0, 1.0, 1.0]}, "slopes: need 2 per operator"),
        ({"thresholds": [1.0, 2.0, 3.0, 4.0]}, "thresholds[0] must be 0"),
    ],
)
def test_bad_parameters_are_refused_by_name(change, message):
    args = {
        "thresholds": [0.0, 1.0, 2.0, 3.0],
        "knots": [[0.0, 1.0, 2.0]] * 4,
        "slopes": [[1.0, 1.0]] * 4,
    }
    args.update(change)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        ShapedPrandtlIshlinskii(**args)


def _bouc_wen_records():
    """Bouc-Wen (beta = gamma) triangles 0 -> p -> -n -> 0 from rest, like the bimorph."""
    recs = []
    for peak in (30.0, 60.0, 90.0):
        for under in (0.0, 15.0):
            up = np.linspace(0.0, peak, 500)
            down = np.linspace(peak, -under, 500)
            back = np.linspace(-under, 0.0, max(2, int(500 * under / peak)))
            x = np.concatenate([up, down, back if under else []])
            bw = BoucWenHysteresis(0.024751, 0.0123753, 0.0123753, 1.44007e-3, 0.0251942, 1e3)
            recs.append((x, bw.process(x)))
    return recs


def test_fit_follows_a_bouc_wen_loop_the_modified_pi_cannot():
    recs = _bouc_wen_records()
    r = uniform_thresholds(90.0, 10)
    shaped, fit_s = fit_shaped_pi_records(recs, r, n_knots=10)
    modified, fit_m = fit_modified_pi_records(recs, r, n_dead_zones=3)
    err = [np.max(np.abs(np.concatenate(simulate_records(m, recs)) - np.concatenate(
        [y for _, y in recs]))) for m in (shaped, modified)]  # fmt: skip
    assert fit_s > 99.5 and fit_s > fit_m
    assert err[0] < 0.4 * err[1]
    assert err[0] < 0.01 * np.ptp(np.concatenate([y for _, y in recs]))
    # the fitted model starts demagnetised at the first sample, like the records
    assert np.array_equal(shaped.initial_state, np.zeros(r.size))


def test_fit_refuses_bad_knot_counts():
    with pytest.raises(ValueError, match="n_knots"):
        fit_shaped_pi_records(_bouc_wen_records()[:1], [0.0, 10.0], n_knots=1)


def test_inverse_process_in_blocks_with_holds_and_nan_equals_step():
    """The segment walk of the inverse: any split into blocks, held targets, a
    non-finite target and an immediate reversal give step()'s values bit for bit, and
    the forward model reproduces every target."""
    m = _model(7)
    y = m.process(_wander(seed=11))
    y[500:520] = y[500]  # a hold
    y[700] = np.nan
    y[901] = y[900] - 1e-9  # a one-sample reversal
    m.reset()
    inv = m.inverse()
    stepped = np.array([inv.step(v) for v in y])
    for size in (1, 7, 100, len(y)):
        inv.reset()
        blocks = [inv.process(y[k : k + size]) for k in range(0, len(y), size)]
        assert np.array_equal(np.concatenate(blocks), stepped, equal_nan=True)
    assert math.isnan(stepped[700])
    ok = np.isfinite(y)
    m.reset()
    np.testing.assert_allclose(m.process(stepped[ok]), y[ok], rtol=0, atol=1e-15)
    assert np.all(np.diff(stepped[:500]) * np.diff(y[:500]) >= 0)  # monotone per branch
