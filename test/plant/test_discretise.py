"""plant/discretise.py: numpy's expm agrees with scipy.linalg.expm to rounding, and
with the closed form of a mode's transition matrix as closely as scipy's does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from piezo_openloop.plant.discretise import expm, shape_hold


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("scale", [1e-4, 0.05, 0.5, 3.0, 40.0])
def test_expm_agrees_with_scipy(n: int, scale: float) -> None:
    rng = np.random.default_rng(n)
    for _ in range(10):
        a = rng.normal(size=(n, n)) * scale
        ref = scipy_expm(a)
        np.testing.assert_allclose(expm(a), ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_expm_of_zero_and_of_a_diagonal() -> None:
    np.testing.assert_array_equal(expm(np.zeros((3, 3))), np.eye(3))
    d = np.array([-2000.0, -3.0, 0.5])
    np.testing.assert_allclose(np.diag(expm(np.diag(d))), np.exp(d), rtol=1e-13)


def mode_transition(wn: float, zeta: float, dt: float) -> np.ndarray:
    """exp([[0, 1], [-wn^2, -2 zeta wn]] dt), underdamped, in closed form."""
    wd, s = wn * math.sqrt(1.0 - zeta * zeta), -zeta * wn
    c, sn = math.cos(wd * dt), math.sin(wd * dt)
    return math.exp(s * dt) * np.array(
        [[c - s / wd * sn, sn / wd], [-(wn * wn) * sn / wd, c + s / wd * sn]]
    )


@pytest.mark.parametrize("f_hz", [50.0, 500.0, 2000.0, 8000.0])
@pytest.mark.parametrize("dt", [1e-5 / 3, 1e-4, 1e-3])
def test_a_lightly_damped_mode_matches_its_closed_form(f_hz: float, dt: float) -> None:
    """The plant's modes (a norm of wn^2 dt, up to 2.5e3 here): as close to the closed
    form as scipy's expm, element by element."""
    wn, zeta = 2 * math.pi * f_hz, 0.02
    a = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]]) * dt
    exact = mode_transition(wn, zeta, dt)
    err = np.abs(expm(a) - exact) / np.abs(exact)
    scipy_err = np.abs(scipy_expm(a) - exact) / np.abs(exact)
    assert err.max() <= max(10 * scipy_err.max(), 1e-14)


@pytest.mark.parametrize("tau", [0.0, 2e-5])
def test_shape_hold_of_a_lightly_damped_mode_agrees_with_scipy(tau: float) -> None:
    """A 2 kHz mode at 10 kHz: the augmented system (Van Loan) of the shape hold."""
    wn, zeta, dt = 2 * np.pi * 2000.0, 0.02, 1e-4
    a = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    b = np.array([0.0, wn**2])
    phi, b_prev, b_cur, _ = shape_hold(a, b, dt, tau)
    np.testing.assert_allclose(phi, mode_transition(wn, zeta, dt), rtol=1e-13)
    m = np.zeros((5, 5))
    m[:2, :2], m[:2, 3] = a, b
    if tau:
        m[:2, 2], m[2, 2] = -b, -1.0 / tau
    e = scipy_expm(m * dt)
    np.testing.assert_allclose(phi, e[:2, :2], rtol=1e-12)
    np.testing.assert_allclose(b_prev + b_cur, e[:2, 3], rtol=1e-12)
