"""DiscreteTransferFunction: DF-II-T streaming, lfilter equivalence, ZOH discretisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from piezo_openloop.core.linear import DiscreteTransferFunction


def _random_filter() -> DiscreteTransferFunction:
    # a stable 3rd-order filter with a0 != 1 to exercise normalisation
    b = [0.4, -0.2, 0.1, 0.05]
    a = np.poly([0.9, 0.5 + 0.3j, 0.5 - 0.3j]).real * 2.0
    return DiscreteTransferFunction(b, a)


def test_step_equals_process_and_lfilter():
    rng = np.random.default_rng(0)
    x = rng.normal(size=500)
    f = _random_filter()
    stepped = np.array([f.step(v) for v in x])
    f.reset()
    chunked = np.concatenate([f.process(x[:123]), f.process(x[123:124]), f.process(x[124:])])
    ref = signal.lfilter(f.b, f.a, x)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(stepped - chunked)) <= 1e-12 * scale
    assert np.max(np.abs(stepped - ref)) <= 1e-12 * scale
    assert f.a[0] == 1.0


def test_state_continues_between_step_and_process():
    rng = np.random.default_rng(1)
    x = rng.normal(size=200)
    f = _random_filter()
    ref = np.array([f.step(v) for v in x])
    f.reset()
    mixed = [f.step(v) for v in x[:50]] + list(f.process(x[50:150])) + [f.step(v) for v in x[150:]]
    assert np.allclose(mixed, ref, rtol=0, atol=1e-12)


def test_free_response_and_feedthrough_predict_output():
    f = _random_filter()
    f.process(np.ones(10))
    pred = f.free_response() + f.feedthrough * 0.7
    assert f.step(0.7) == pytest.approx(pred, abs=1e-15)


def test_zoh_first_order_is_exact_at_samples():
    tau, ts = 0.02, 1e-3
    f = DiscreteTransferFunction.from_continuous([1.0], [tau, 1.0], ts)
    y = f.process(np.ones(100))
    k = np.arange(100)
    assert np.allclose(y, 1 - np.exp(-k * ts / tau), rtol=0, atol=1e-14)
    assert f.feedthrough == 0.0  # strictly proper


def test_dc_gain_and_steady_state():
    f = DiscreteTransferFunction.from_continuous([3.0], [1e-4, 0.01, 1.0], 1e-3)
    assert f.dc_gain() == pytest.approx(3.0, rel=1e-12)
    f.set_steady_state(2.0)
    assert np.allclose(f.process(np.full(5, 2.0)), 6.0, rtol=1e-12)


def test_params_round_trip():
    f = _random_filter()
    g = DiscreteTransferFunction.from_params(f.to_params())
    x = np.linspace(-1, 1, 50)
    assert np.array_equal(f.process(x), g.process(x))


def test_pure_gain_block():
    f = DiscreteTransferFunction([2.0], [4.0])
    assert f.order == 0
    assert f.step(3.0) == 1.5
    assert np.array_equal(f.process([1.0, 2.0]), [0.5, 1.0])


@pytest.mark.parametrize(
    ("args", "word"),
    [(([], [1.0]), "b"), (([1.0], [0.0, 1.0]), "a"), (([1.0], [np.nan]), "a")],
)
def test_bad_coefficients(args, word):
    with pytest.raises(ValueError, match=word):
        DiscreteTransferFunction(*args)


def test_bad_discretisation_arguments():
    with pytest.raises(ValueError, match="Ts"):
        DiscreteTransferFunction.from_continuous([1.0], [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="num"):
        DiscreteTransferFunction.from_continuous([1.0, 0.0, 0.0], [1.0, 1.0], 1e-3)
    with pytest.raises(ValueError, match="state"):
        _random_filter().state = [0.0]
