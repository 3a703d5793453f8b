"""Rate-dependent PI: ARX identification, stable inverse, compensation at 20 Hz."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete

from piezo_openloop.core.hysteresis import (
    DiscreteTransferFunction,
    PrandtlIshlinskii,
    RateDependentPI,
    hysteresis_from_params,
    identify_arx,
    identify_rate_dependent_pi,
    scale_hysteresis,
    stable_inverse,
)

TS = 1e-3  # s (1 kHz, as in the bimorph paper)


def _low_pass(f_n=50.0, zeta=0.7):
    wn = 2 * np.pi * f_n
    b, a, _ = cont2discrete(([wn**2], [1.0, 2 * zeta * wn, wn**2]), TS, method="zoh")
    return DiscreteTransferFunction(np.ravel(b), a, TS)


def _static_pi():
    r = np.linspace(0.0, 30.0, 8)
    return PrandtlIshlinskii(r, np.r_[0.6, np.full(7, 0.1)] * 1e-6)


def test_transfer_function_step_equals_process():
    g = _low_pass()
    u = np.random.default_rng(0).normal(size=3000)
    y = g.process(u[:1000])
    y = np.concatenate([y, g.process(u[1000:])])
    g.reset()
    stepped = np.array([g.step(v) for v in u])
    np.testing.assert_allclose(stepped, y, rtol=0, atol=1e-12 * np.max(np.abs(y)))
    assert g.dc_gain() == pytest.approx(1.0, rel=1e-9)


def test_scale_hysteresis_scales_the_rate_dependent_output():
    model = RateDependentPI(_static_pi(), _low_pass())
    p = model.to_params()
    scaled = hysteresis_from_params(scale_hysteresis(p, 1.5))
    assert "offset" not in scale_hysteresis(p, 1.5)  # only its static part has one
    x = 20.0 * np.sin(np.linspace(0.0, 6 * np.pi, 600)) + 20.0
    np.testing.assert_allclose(scaled.process(x), 1.5 * model.process(x), rtol=1e-12)
    assert p == model.to_params()  # the input tree is left as it was


def test_identify_arx_recovers_a_known_model():
    g = _low_pass()
    u = np.random.default_rng(1).normal(size=4000)
    y = g.process(u)
    model, fit = identify_arx(u, y, na=2, nb=2, nk=1, sample_period=TS)
    np.testing.assert_allclose(model.a, g.a, atol=1e-9)
    np.testing.assert_allclose(model.b, g.b, atol=1e-9)
    assert model.b[0] == 0.0 and fit > 99.99
    with pytest.raises(ValueError, match="nb"):
        identify_arx(u, y, 2, 0, 1, TS)


def test_stable_inverse_delay_and_replaced_zeros():
    g = _low_pass()  # ZOH zero at about -0.86
    g_inv, delay = stable_inverse(g, max_zero_radius=0.9)
    assert delay == 1
    u = np.random.default_rng(2).normal(size=500)
    y = g.process(g_inv.process(u))
    np.testing.assert_allclose(y[1:], u[:-1], atol=1e-10)  # exact up to the delay
    g_inv2, _ = stable_inverse(g, max_zero_radius=0.5)  # zero replaced by its DC gain
    poles = np.roots(np.trim_zeros(g_inv2.a, "b"))
    assert np.all(np.abs(poles) < 0.5)  # the zero at -0.86 is not a pole of the inverse
    assert g_inv2.dc_gain() * g.dc_gain() == pytest.approx(1.0, rel=1e-9)
    # non-minimum-phase zero outside the unit circle is replaced: inverse stays stable
    nmp = DiscreteTransferFunction([0.0, 1.0, -1.5], [1.0, -0.5], TS)
    nmp_inv, _ = stable_inverse(nmp)
    step = nmp_inv.process(np.ones(200))
    assert np.all(np.isfinite(step)) and abs(step[-1] - 1 / nmp.dc_gain()) < 1e-9


def test_rate_dependent_compensation_beats_static_inverse_at_20_hz():
    plant = RateDependentPI(_static_pi(), _low_pass())
    t = np.arange(0.0, 4.0, TS)
    x_id = 30.0 * np.sin(2 * np.pi * (0.5 + 5.0 * t) * t)  # chirp 0.5..40 Hz, 30 V
    model, fit = identify_rate_dependent_pi(x_id, plant.process(x_id), _static_pi(), TS)
    assert fit > 99.9
    t = np.arange(0.0, 1.0, TS)
    y_ref = 0.8 * _static_pi().loading_curve(30.0) * np.sin(2 * np.pi * 20.0 * t)
    amp = np.max(np.abs(y_ref))
    plant.reset()
    err_static = plant.process(_static_pi().inverse().process(y_ref)) - y_ref
    plant.reset()
    comp = model.inverse()
    y_comp = plant.process(comp.process(y_ref))
    err_comp = y_comp - y_ref
    d = comp.delay_samples
    err_aligned = y_comp[d:] - y_ref[: y_ref.size - d]
    assert np.max(np.abs(err_static)) > 0.5 * amp  # the static inverse lags badly
    assert np.max(np.abs(err_comp)) < 0.25 * np.max(np.abs(err_static))
    assert np.max(np.abs(err_aligned)) < 1e-6 * amp  # exact apart from the 1-sample delay
    comp.reset()
    stepped = np.array([comp.step(v) for v in y_ref[:300]])
    comp.reset()
    np.testing.assert_allclose(stepped, comp.process(y_ref[:300]), rtol=1e-12, atol=1e-9)
