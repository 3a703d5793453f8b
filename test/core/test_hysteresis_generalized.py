"""Generalized PI (core/hysteresis/generalized.py): streaming, envelopes, the numerical
inverse on a loop whose rising and falling branches curve differently, parameters."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    GeneralizedPrandtlIshlinskii,
    HysteresisCompensator,
    PrandtlIshlinskii,
    hysteresis_from_params,
    scale_hysteresis,
)

R = np.arange(10) * 14.0  # V, uniform over -20..120 V
W = np.r_[0.25e-6, np.linspace(0.12e-6, 0.02e-6, 9)]  # m/V
ENV = (-20.0, 120.0)
CURV = (-0.3, 0.1)  # the foreign family's asymmetric loops: c_rise < c_fall
#: inverse(forward(v)) recovers v to this (V): the solver's tolerance is 1e-12 of the
#: output scale (sum of the weights times the range), about 1e-10 V here
INVERSE_TOL_V = 1e-8


#: shapes with two knots each: G_i(z) = w_i (z - K0), the generalized PI with weights
K0 = -200.0
KNOTS = np.column_stack([np.full(R.size, K0), np.full(R.size, 400.0)])
#: curved shapes (4 knots over each operator's range), a density varying along the loop
KNOTS4 = np.array([np.linspace(-20 - r, 120 + r, 4) for r in R])
SLOPES4 = W[:, None] * np.array([[1.4, 1.0, 0.6]])


def _model(curvature=CURV, offset: float = 0.0, shaped: bool = False):
    knots, slopes = (KNOTS4, SLOPES4) if shaped else (KNOTS, W[:, None])
    return GeneralizedPrandtlIshlinskii(
        R, knots, slopes, ENV, curvature, offset, initial_state=np.zeros(R.size)
    )


def _drive(fs: float = 2000.0) -> np.ndarray:
    """Decaying sine with a 7 Hz ripple (minor loops), clipped to the range (V)."""
    t = np.arange(0, 6.0, 1 / fs)
    x = 50 + 70 * np.sin(2 * np.pi * 0.5 * t) * np.exp(-t / 5) + 4 * np.sin(2 * np.pi * 7 * t)
    return np.clip(x, *ENV)


@pytest.mark.parametrize("shaped", [False, True], ids=["weights", "shaped"])
def test_step_equals_process_bit_for_bit_with_the_state_carried_over(shaped):
    x = _drive()
    m = _model(shaped=shaped)
    by_step = np.array([m.step(v) for v in x])
    m.reset()
    half = x.size // 2
    by_blocks = np.concatenate([m.process(x[:half]), m.process(x[half:])])
    assert np.array_equal(by_step, by_blocks)


def test_zero_curvature_and_linear_shapes_are_the_plain_pi():
    x = _drive()
    pi = PrandtlIshlinskii(R, W, offset=float(W.sum() * -K0), initial_state=np.zeros(R.size))
    y = _model((0.0, 0.0)).process(x)
    assert np.max(np.abs(y - pi.process(x))) <= 1e-12 * np.ptp(y)


def test_rising_and_falling_branches_curve_differently():
    """On a full triangle the rising branch bends down (c_u < 0), the falling one up
    (c_d > 0) relative to the same model without curvature."""
    up = np.linspace(-20, 120, 2001)
    x = np.concatenate([up, up[::-1]])
    d = _model().process(x) - _model((0.0, 0.0)).process(x)
    mid_up, mid_dn = 1000, 3001  # 50 V on either branch
    assert d[mid_up] < -1e-7 and d[mid_dn] > 1e-7


@pytest.mark.parametrize("shaped", [False, True], ids=["weights", "shaped"])
def test_inverse_of_forward_recovers_the_drive_on_a_foreign_like_loop(shaped):
    x = _drive()
    m = _model(shaped=shaped)
    y = m.process(x)
    m.reset()
    inv = m.inverse()
    x_back = inv.process(y)
    assert np.max(np.abs(x_back - x)) <= INVERSE_TOL_V
    inv.reset()
    assert np.array_equal(np.array([inv.step(v) for v in y]), x_back)


def test_inverse_from_the_current_state_takes_over_a_running_model():
    x = _drive()
    m = _model()
    m.process(x[:3000])
    inv = m.inverse(current_state=True)
    assert np.max(np.abs(inv.process(m.process(x[3000:])) - x[3000:])) <= INVERSE_TOL_V


def test_compensator_runs_the_inverse_and_a_non_finite_target_passes_through():
    comp = HysteresisCompensator.from_params(_model().to_params())
    out = comp.process(np.array([1e-6, np.nan, 2e-6]))
    assert np.isnan(out[1]) and np.all(np.isfinite(out[[0, 2]]))
    assert comp.delay_samples == 0


def test_params_round_trip_and_scaling():
    m = _model(offset=1e-6, shaped=True)
    back = hysteresis_from_params(m.to_params())
    x = _drive()
    assert np.array_equal(back.process(x), _model(offset=1e-6, shaped=True).process(x))
    doubled = hysteresis_from_params(scale_hysteresis(m.to_params(), 2.0))
    y = _model(offset=1e-6, shaped=True).process(x)
    assert np.allclose(doubled.process(x), 2 * y, rtol=1e-12)
    inv_params = m.inverse().to_params()
    assert hysteresis_from_params(inv_params).to_params() == inv_params


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"slopes": np.r_[0.0, W[1:]][:, None]}, "operator 0"),
        ({"slopes": np.r_[W[:-1], -1e-9][:, None]}, "operator 0"),
        ({"knots": KNOTS[:, ::-1]}, "increasing"),
        ({"curvature": (1.0, 0.0)}, "curvature"),
        ({"curvature": (0.9, -0.9)}, "too large"),
        ({"envelope_v": (5.0, 5.0)}, "envelope_v"),
    ],
)
def test_invalid_parameters_are_refused(kwargs, match):
    args = {"thresholds": R, "knots": KNOTS, "slopes": W[:, None], "envelope_v": ENV,
            "curvature": CURV, **kwargs}  # fmt: skip
    with pytest.raises(ValueError, match=match):
        GeneralizedPrandtlIshlinskii(**args)
