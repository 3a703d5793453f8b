"""SecondOrderModel and identify_second_order (docs/models.md s.4)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.dynamics import SecondOrderModel, identify_second_order


@pytest.mark.parametrize("zeta", [0.02, 0.41, 1.0, 1.8])
def test_zoh_discretisation_samples_the_step_response(zeta):
    m = SecondOrderModel(3089.0, zeta, 2e-6)
    ts = 1e-4
    t = np.arange(200) * ts
    y = m.to_discrete(ts).process(np.ones(t.size))
    assert np.max(np.abs(y - m.step_response(t))) <= 1e-7 * 2e-6


def test_step_response_overshoot_matches_formula():
    zeta = 0.1
    m = SecondOrderModel(2 * np.pi * 100, zeta)
    t = np.linspace(0, 0.05, 50001)
    peak = np.max(m.step_response(t))
    assert peak - 1 == pytest.approx(np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)), rel=1e-5)
    assert m.step_response([-1.0])[0] == 0.0


def test_frequency_response_static_gain_and_resonance():
    m = SecondOrderModel(1000.0, 0.05, 3.0)
    h = m.frequency_response([1e-3, 1000.0])
    assert abs(h[0]) == pytest.approx(3.0, rel=1e-9)
    assert abs(h[1]) == pytest.approx(3.0 / (2 * 0.05), rel=1e-9)


def test_params_round_trip():
    m = SecondOrderModel(123.0, 0.3, 4e-6)
    m2 = SecondOrderModel.from_params(m.to_params())
    assert (m2.wn, m2.zeta, m2.gain) == (123.0, 0.3, 4e-6)
    with pytest.raises(ValueError, match="zeta"):
        SecondOrderModel.from_params({"wn": 1.0})


@pytest.mark.parametrize(
    ("wn", "zeta", "ts"),
    [(2 * np.pi * 450, 0.02, 1e-4), (3089.0, 0.41, 2e-5), (2 * np.pi * 100, 0.05, 1e-3)],
)
def test_identify_noisy_step(wn, zeta, ts):
    rng = np.random.default_rng(7)
    true = SecondOrderModel(wn, zeta, 20e-6)
    t = np.arange(0, 0.1, ts)
    u = np.where(t >= 0.01, 1.0, 0.0)
    y = 1e-6 + true.to_discrete(ts).process(u) + rng.normal(0, 0.2e-6, t.size)  # 1 % noise
    model, fit = identify_second_order(t, u, y)
    assert model.wn == pytest.approx(wn, rel=0.02)
    assert model.zeta == pytest.approx(zeta, rel=0.02)
    assert model.gain == pytest.approx(20e-6, rel=0.02)
    assert fit > 90.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="wn"):
        SecondOrderModel(0.0, 0.1)
    with pytest.raises(ValueError, match="zeta"):
        SecondOrderModel(1.0, -0.1)
    t = np.arange(100) * 1e-3
    with pytest.raises(ValueError, match="u"):
        identify_second_order(t, np.ones(100), np.ones(100))
    t_bad = t.copy()
    t_bad[50] += 3e-4
    with pytest.raises(ValueError, match="t"):
        identify_second_order(t_bad, (t > 0.01).astype(float), np.ones(100))
