"""The rate-dependent modified PI (identify/rate_modified_fit.py, docs/models.md s.2
"Rate-dependent modified PI"): fitted on a record of its own structure, its params
round trip, its inverse runs, and the selection offers it for a lagged loop."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    DeadZoneSuperposition,
    ModifiedPrandtlIshlinskii,
    PrandtlIshlinskii,
    RateDependentPI,
    hysteresis_from_params,
    uniform_thresholds,
)
from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.identify.hysteresis_fit import fit_rate_dependent_pi_records, lag_filter
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.rate_modified_fit import fit_rate_dependent_modified_pi_records
from piezo_openloop.identify.selection import candidates

TS = 0.005  # s (200 Hz)


def _plant() -> RateDependentPI:
    """A lagged loop whose branches curve differently: S saturates the top."""
    r = uniform_thresholds(3.6, 4)
    pi = PrandtlIshlinskii(r, [8e-6, 3e-6, 2e-6, 1e-6], offset=0.0, initial_state=np.zeros(4))
    dz = DeadZoneSuperposition([0.0, 15e-6, 30e-6], [1.0, -0.3, -0.4])
    b, a = lag_filter(1, 0.6)
    return RateDependentPI(
        ModifiedPrandtlIshlinskii(pi, dz, -20e-6), DiscreteTransferFunction(b, a, TS), settled=True
    )


def _drive(n: int = 6000) -> np.ndarray:
    t = np.arange(n) * TS
    env = 1.0 - 0.6 * (t / t[-1])  # loops of falling amplitude
    return 1.8 - 1.8 * env * np.cos(2 * np.pi * 1.0 * t)


def test_the_fit_draws_bent_branches_the_plain_lagged_pi_cannot_and_its_inverse_runs():
    plant = _plant()
    x = _drive()
    plant.reset()
    y = plant.process(x)
    model, fit = fit_rate_dependent_modified_pi_records(
        [(x, y)], uniform_thresholds(3.6, 8), TS, 1, 0.6, n_dead_zones=3, rest=0.0
    )
    plain = fit_rate_dependent_pi_records([(x, y)], uniform_thresholds(3.6, 8), TS, 1, 0.6, 0.0)[1]
    # S's levels are quantiles of P's output, not the plant's kinks: close, not exact
    assert fit > 97.0 and fit > plain + 10.0, (fit, plain)
    inner = model.pi
    assert isinstance(inner, ModifiedPrandtlIshlinskii)
    # S is increasing on every segment (its inverse exists): cumulative slopes > 0
    assert np.all(np.cumsum(inner.dead_zone.weights) > 0)
    again = hysteresis_from_params(model.to_params())
    again.reset()
    model.reset()
    assert np.allclose(again.process(x), model.process(x), rtol=0, atol=1e-15)
    inv = again.inverse()
    inv.reset()
    again.reset()
    x_back = inv.process(again.process(x))
    # G G^+ = z^-1: the inverse returns the drive one sample late
    assert np.max(np.abs(x_back[10:] - x[9:-1])) < 1e-9


def test_a_plain_pi_behind_the_lag_is_not_bent():
    """On a rate-dependent PI's own record the dead zones stay linear (S's slopes near 1)."""
    r = uniform_thresholds(3.6, 4)
    pi = PrandtlIshlinskii(r, [8e-6, 3e-6, 2e-6, 1e-6], initial_state=np.zeros(4))
    b, a = lag_filter(0, 0.7)
    plant = RateDependentPI(pi, DiscreteTransferFunction(b, a, TS), settled=True)
    x = _drive()
    plant.reset()
    y = plant.process(x)
    model, fit = fit_rate_dependent_modified_pi_records(
        [(x, y)], r, TS, 0, 0.7, n_dead_zones=2, rest=0.0
    )
    assert fit > 99.9
    slopes = np.cumsum(model.pi.dead_zone.weights)
    assert np.allclose(slopes, 1.0, atol=0.02), slopes


def test_too_few_dead_zones_is_an_error():
    x = _drive(400)
    with pytest.raises(ValueError, match="n_dead_zones"):
        fit_rate_dependent_modified_pi_records([(x, x * 1e-6)], [0.0, 1.0], TS, 0, 0.5, 0)


def test_selection_offers_it_beside_the_plain_pi_for_a_lagged_loop():
    ev = {"rate_dependent": True, "several_amplitudes": False}
    opts = IdentifyOptions.from_any({"hysteresis_model": "auto", "n_operators": 4})
    models = {c.model for c in candidates(opts, True, ev)}
    assert models == {"pi", "rate_dependent_pi", "rate_dependent_modified_pi"}
