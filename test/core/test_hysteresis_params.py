"""to_params/from_params round trips, hysteresis_from_params, HysteresisCompensator."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    DeadZoneSuperposition,
    DiscreteTransferFunction,
    HysteresisCompensator,
    ModifiedPrandtlIshlinskii,
    PrandtlIshlinskii,
    RateDependentPI,
    hysteresis_from_params,
)
from piezo_openloop.params.files import dump_params, load_params


def _pi():
    return PrandtlIshlinskii(
        [0.0, 10.0, 20.0], [0.8e-6, 0.3e-6, 0.1e-6], offset=1e-6, initial_state=[0, 1, -2]
    )


def _models():
    dz = DeadZoneSuperposition([-1e-5, 0.0, 2e-5], [0.3, 1.0, -0.2])
    g = DiscreteTransferFunction([0.0, 0.0425, 0.0367], [1.0, -1.565, 0.6442], 1e-3)
    return [_pi(), ModifiedPrandtlIshlinskii(_pi(), dz, 3e-6), RateDependentPI(_pi(), g)]


def _leaves_ok(tree):
    for value in tree.values():
        if isinstance(value, dict):
            _leaves_ok(value)
        elif isinstance(value, list):
            assert all(isinstance(v, float) for v in value)
        else:
            assert isinstance(value, (float, int, str, bool))


@pytest.mark.parametrize("index", range(3))
def test_params_round_trip_through_yaml(tmp_path, index):
    model = _models()[index]
    params = model.to_params()
    _leaves_ok(params)
    path = tmp_path / "model.yaml"
    dump_params({"hysteresis": params}, path)
    loaded = hysteresis_from_params(load_params(path)["hysteresis"])
    assert type(loaded) is type(model)
    x = 30.0 * np.sin(np.linspace(0, 20, 800))
    np.testing.assert_allclose(loaded.process(x), model.process(x), rtol=1e-13, atol=0)
    inv = model.inverse()
    inv2 = hysteresis_from_params(inv.to_params())
    model.reset()
    y = model.process(x)
    np.testing.assert_allclose(inv2.process(y), inv.process(y), rtol=1e-13, atol=1e-20)


def test_compensator_is_the_inverse_and_rebuilds_from_params():
    for model in _models():
        comp = HysteresisCompensator.from_params(model.to_params())
        x = 25.0 * np.sin(np.linspace(0, 12, 600))
        y = model.process(x)
        v = comp.process(y)
        comp.reset()
        stepped = np.array([comp.step(q) for q in y])
        np.testing.assert_allclose(stepped, v, rtol=1e-12, atol=1e-12)
        if not isinstance(model, RateDependentPI):
            np.testing.assert_allclose(v, x, atol=1e-10)
        assert comp.to_params() == model.to_params()
    assert HysteresisCompensator(_models()[2]).delay_samples == 1


def test_bad_params_name_the_problem():
    with pytest.raises(ValueError, match="type"):
        hysteresis_from_params({"type": "preisach"})
    with pytest.raises(ValueError, match="weights"):
        hysteresis_from_params({"type": "pi", "thresholds": [0.0]})
    with pytest.raises(ValueError, match="inverse"):
        HysteresisCompensator.from_params(_models()[1].inverse().to_params())
    with pytest.raises(ValueError, match="model"):
        HysteresisCompensator(_models()[1].inverse())  # an inverse is not a forward model
