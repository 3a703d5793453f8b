"""Modified PI (Kuhnen 2003): dead-zone superposition, exact inverse, asymmetric loops."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    DeadZoneSuperposition,
    ModifiedPrandtlIshlinskii,
    PrandtlIshlinskii,
    branch_errors,
    dead_zone_operator,
    identify_modified_pi,
    identify_pi,
    uniform_thresholds,
)


def _asymmetric_record():
    """Loops 90/60/30 V through a fine PI followed by a convex output map (m)."""
    t = np.arange(0.0, 10.0, 2e-3)
    tri = 1.0 - np.abs(t / 5.0 - 1.0)
    x = np.concatenate([p * tri for p in (90.0, 60.0, 30.0)])
    r = np.linspace(0.0, 90.0, 60)
    true = PrandtlIshlinskii(r, 0.45 * np.r_[0.6e-6, 0.5e-6 * np.exp(-r[1:] / 25.0)])
    v = true.process(x)
    return x, v + 0.4 * v**2 / np.max(v)


def test_dead_zone_operator():
    v = np.array([-3.0, -1.0, 0.0, 1.0, 3.0])
    np.testing.assert_array_equal(dead_zone_operator(v, 2.0), [0, 0, 0, 0, 1.0])
    np.testing.assert_array_equal(dead_zone_operator(v, -2.0), [-1.0, 0, 0, 0, 0])
    np.testing.assert_array_equal(dead_zone_operator(v, 0.0), v)


def test_dead_zone_superposition_inverse_and_monotonicity_check():
    s = DeadZoneSuperposition([-2.0, -1.0, 0.0, 1.0, 3.0], [0.5, -0.3, 1.0, 0.8, -1.2])
    v = np.linspace(-10, 10, 2001)
    y = s.evaluate(v)
    assert np.all(np.diff(y) > 0)
    np.testing.assert_allclose(s.inverse().evaluate(y), v, atol=1e-12)
    np.testing.assert_allclose([s(float(q)) for q in v], y, rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match="cumulative slope"):
        DeadZoneSuperposition([0.0, 1.0], [1.0, -1.5])
    with pytest.raises(ValueError, match="0.0"):
        DeadZoneSuperposition([1.0, 2.0], [1.0, 1.0])


@pytest.mark.parametrize("seed", range(3))
def test_modified_pi_inverse_is_exact(seed):
    rng = np.random.default_rng(seed)
    r = np.r_[0.0, np.sort(rng.uniform(0.5, 20.0, 7))]
    pi = PrandtlIshlinskii(r, np.r_[1.0, rng.uniform(0.0, 0.5, 7)], offset=0.2)
    pi.process(rng.normal(size=100).cumsum())
    pi = PrandtlIshlinskii(r, pi.weights, pi.offset, initial_state=pi.state)
    dz = DeadZoneSuperposition([-4.0, -1.0, 0.0, 2.0, 5.0], [0.2, 0.4, 1.0, 0.5, -0.6])
    model = ModifiedPrandtlIshlinskii(pi, dz, offset=-1.5)
    x = 10 * np.tanh(np.cumsum(rng.normal(size=4000)) / 15)
    inv = model.inverse()
    x_back = inv.process(model.process(x))
    assert np.max(np.abs(x_back - x)) <= 1e-12 * np.max(np.abs(x))
    model.reset()
    inv.reset()
    y = model.process(x)
    model.reset()
    y_back = model.process(inv.process(y))
    assert np.max(np.abs(y_back - y)) <= 1e-12 * np.max(np.abs(y))
    model.reset()
    stepped = np.array([model.step(v) for v in x])
    np.testing.assert_allclose(stepped, y, rtol=1e-12, atol=1e-12 * np.max(np.abs(y)))


def test_modified_pi_beats_plain_pi_on_each_branch_of_an_asymmetric_loop():
    x, y = _asymmetric_record()
    r = uniform_thresholds(90.0, 8)
    plain, fit_plain = identify_pi(x, y, r)
    modified, fit_mod = identify_modified_pi(x, y, r, n_dead_zones=3)
    assert fit_mod > fit_plain
    e_plain = branch_errors(x, y - plain.process(x))
    e_mod = branch_errors(x, y - modified.process(x))
    for branch in ("rising", "falling"):
        span_plain = e_plain[f"{branch}_max"] - e_plain[f"{branch}_min"]
        span_mod = e_mod[f"{branch}_max"] - e_mod[f"{branch}_min"]
        assert span_mod < 0.5 * span_plain
    modified.reset()
    x_back = modified.inverse().process(modified.process(x))
    assert np.max(np.abs(x_back - x)) <= 1e-12 * 90.0


def test_branch_errors_splits_by_direction():
    x = np.array([0.0, 1.0, 2.0, 2.0, 1.0, 0.0])
    err = np.array([0.1, 0.2, 0.3, 0.4, -0.5, -0.6])
    out = branch_errors(x, err)
    assert out["rising_min"] == 0.1 and out["rising_max"] == 0.4  # hold keeps direction
    assert out["falling_min"] == -0.6 and out["falling_max"] == -0.5
    assert out["rising_count"] == 4 and out["falling_count"] == 2
    assert np.isnan(branch_errors([0.0, 1.0], [0.0, 0.0])["falling_min"])
    with pytest.raises(ValueError, match="err"):
        branch_errors(x, err[:3])
