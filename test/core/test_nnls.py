"""core/nnls.py: numpy's NNLS gives scipy.optimize.nnls's solution (unique: full rank)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls as scipy_nnls

from piezo_openloop.core.creep.log_kernel import log_uniform_time_constants
from piezo_openloop.core.nnls import nnls


@pytest.mark.parametrize("seed", range(40))
def test_random_problems_agree_with_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(30, 8))
    b = rng.normal(size=30)
    x, res = nnls(a, b)
    ref, ref_res = scipy_nnls(a, b)
    assert (x >= 0).all()
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)
    assert res == pytest.approx(ref_res, rel=1e-12)


@pytest.mark.parametrize("n_elements", [1, 3, 12, 20])
@pytest.mark.parametrize("lam", [0.0, 0.05, 0.2])
def test_the_plant_log_creep_fit_agrees_with_scipy(n_elements: int, lam: float) -> None:
    """The plant's creep fit (kelvin_voigt.log_creep_kelvin_voigt_fit's problem), 20
    elements included (ill-conditioned)."""
    t = np.geomspace(0.05, 2000.0, 600)
    taus = np.geomspace(0.05, 5000.0, n_elements)
    a = np.column_stack([np.ones_like(t), -np.expm1(-t[:, None] / taus)])
    b = 1.0 + lam * np.log10(t / 0.05)
    x, res = nnls(a, b)
    ref, ref_res = scipy_nnls(a, b)
    np.testing.assert_allclose(a @ x, a @ ref, rtol=0, atol=1e-12)
    assert res <= ref_res + 1e-12


def test_the_log_kernel_fit_agrees_with_scipy() -> None:
    tau = log_uniform_time_constants()
    s = np.r_[0.0, np.logspace(np.log10(0.05 / 100), np.log10(2000 - 0.05), 3000)]
    a, b = -np.expm1(-s[:, None] / tau), np.log10(1 + s / 0.05)
    x, _ = nnls(a, b, maxiter=50 * tau.size)
    np.testing.assert_allclose(x, scipy_nnls(a, b, maxiter=50 * tau.size)[0], atol=1e-12)


def test_too_few_iterations_is_an_error() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(20, 6)), rng.normal(size=20) + 5.0
    with pytest.raises(RuntimeError, match="iterations"):
        nnls(np.abs(a), b, maxiter=1)
