"""Input shapers (docs/models.md s.4) and the exact discrete-time InputShaper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from piezo_openloop.core.dynamics import SecondOrderModel
from piezo_openloop.core.shaping import (
    InputShaper,
    ei_shaper,
    n_impulse_shaper,
    residual_vibration,
    shaper_from_params,
    zv_shaper,
    zvd_shaper,
    zvdd_shaper,
)

WN = 2 * np.pi * 450.0
ZETA = 0.02


def _dv_dw(a, t, w, zeta, h=1e-6):
    return (
        residual_vibration(a, t, w * (1 + h), zeta) - residual_vibration(a, t, w * (1 - h), zeta)
    ) / (2 * h)


def test_zv_and_zvd_closed_form():
    wn, zeta = 1000.0, 0.1
    m = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    half = np.pi / (wn * np.sqrt(1 - zeta**2))
    a, t = zv_shaper(wn, zeta)
    assert a == pytest.approx([1 / (1 + m), m / (1 + m)], rel=1e-14)
    assert t == pytest.approx([0.0, half], rel=1e-14)
    a, t = zvd_shaper(wn, zeta)
    assert a == pytest.approx(np.array([1, 2 * m, m**2]) / (1 + m) ** 2, rel=1e-14)
    assert t == pytest.approx([0.0, half, 2 * half], rel=1e-14)
    a, _ = zvdd_shaper(wn, zeta)
    assert a == pytest.approx(np.array([1, 3 * m, 3 * m**2, m**3]) / (1 + m) ** 3, rel=1e-14)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_n_impulse_zero_vibration_and_unit_gain(n):
    a, t = n_impulse_shaper(n, WN, ZETA)
    assert np.sum(a) == pytest.approx(1.0, abs=1e-15)
    assert residual_vibration(a, t, WN, ZETA) < 1e-12
    assert residual_vibration(a, t, 1.3 * WN, ZETA) > 1e-3  # not trivially zero


def test_zvd_has_zero_derivative_at_design_point_zv_does_not():
    # V >= 0 vanishes at wn, so a central difference is 0 for any zero: use one-sided ones
    def one_sided(a, t, h):
        return (
            residual_vibration(a, t, WN * (1 + h), ZETA) - residual_vibration(a, t, WN, ZETA)
        ) / h

    a, t = zvd_shaper(WN, ZETA)
    assert abs(one_sided(a, t, 1e-5)) < 1e-4
    assert abs(one_sided(a, t, -1e-5)) < 1e-4
    a2, t2 = zv_shaper(WN, ZETA)
    assert abs(one_sided(a2, t2, 1e-5)) > 0.5


def test_residual_vibration_is_vectorised():
    a, t = zv_shaper(WN, ZETA)
    w = np.linspace(0.5, 1.5, 11) * WN
    v = residual_vibration(a, t, w, ZETA)
    assert v.shape == (11,)
    assert v[5] == pytest.approx(residual_vibration(a, t, WN, ZETA), abs=1e-15)
    # one impulse of size 1 leaves everything: V = 1
    assert residual_vibration([1.0], [0.0], w, ZETA) == pytest.approx(np.ones(11))


def test_ei_undamped_closed_form_and_band():
    vtol = 0.05
    a, t = ei_shaper(WN, 0.0, vtol)
    period = 2 * np.pi / WN
    assert a == pytest.approx([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4], abs=1e-9)
    assert t == pytest.approx([0.0, period / 2, period], rel=1e-9)
    # band ends where V climbs back to vtol: cos(pi w/wn) = (3 V - 1)/(1 + V)
    lo = np.arccos((3 * vtol - 1) / (1 + vtol)) / np.pi
    assert residual_vibration(a, t, [lo * WN, (2 - lo) * WN], 0.0) == pytest.approx(
        [vtol, vtol], abs=1e-8
    )


@pytest.mark.parametrize("zeta", [0.02, 0.1])
def test_ei_damped_conditions(zeta):
    vtol = 0.05
    a, t = ei_shaper(WN, zeta, vtol)
    assert np.sum(a) == pytest.approx(1.0, abs=1e-12)
    assert residual_vibration(a, t, WN, zeta) == pytest.approx(vtol, abs=1e-9)
    assert abs(_dv_dw(a, t, WN, zeta)) < 1e-4

    def excess(w):
        return residual_vibration(a, t, w * WN, zeta) - vtol

    lo = optimize.brentq(excess, 0.5, 0.95)
    hi = optimize.brentq(excess, 1.05, 1.6)
    # V at the band ends is vtol, below it inside, and the band is wide (ZVD's is ~0.3 wn)
    assert excess(lo) == pytest.approx(0.0, abs=1e-12)
    assert np.all(
        residual_vibration(a, t, np.linspace(lo, hi, 201)[1:-1] * WN, zeta) <= vtol + 1e-12
    )
    assert hi - lo > 0.35
    za, zt = zvd_shaper(WN, zeta)
    zlo = optimize.brentq(lambda w: residual_vibration(za, zt, w * WN, zeta) - vtol, 0.5, 1.0)
    assert 1 - lo > 1 - zlo


def test_shaper_from_params():
    a, t = shaper_from_params({"type": "zvd", "wn": WN, "zeta": ZETA})
    assert np.array_equal(a, zvd_shaper(WN, ZETA)[0])
    a, _ = shaper_from_params({"type": "n_impulse", "wn": WN, "zeta": ZETA, "n_impulses": 4})
    assert a.size == 4
    a, _ = shaper_from_params({"type": "ei", "wn": WN, "zeta": ZETA, "vtol": 0.1})
    assert residual_vibration(a, _, WN, ZETA) == pytest.approx(0.1, abs=1e-9)
    a, t = shaper_from_params({"type": "custom", "amplitudes": [0.5, 0.5], "times": [0.0, 1e-3]})
    assert list(t) == [0.0, 1e-3]
    with pytest.raises(ValueError, match="type"):
        shaper_from_params({"type": "magic", "wn": 1.0, "zeta": 0.1})
    with pytest.raises(ValueError, match="zeta"):
        shaper_from_params({"type": "zv", "wn": 1.0})


def _residual_ratio(shaper: InputShaper | None, ts: float = 1e-3, oversample: int = 20) -> float:
    """Max |y - 1| after the shaper ends; 450 Hz mode simulated ZOH-exactly at Ts/oversample."""
    n = round(0.1 / ts)
    r = np.ones(n)
    u = shaper.process(r) if shaper is not None else r
    plant = SecondOrderModel(WN, ZETA).to_discrete(ts / oversample)
    y = plant.process(np.repeat(u, oversample))
    t = np.arange(y.size) * ts / oversample
    t_end = (shaper.duration if shaper is not None else 0.0) + ts
    return float(np.max(np.abs(y[t >= t_end] - 1.0)))


@pytest.mark.parametrize("design", [zv_shaper, zvd_shaper, zvdd_shaper])
def test_input_shaper_exact_off_grid_at_1khz(design):
    ts = 1e-3
    a, t = design(WN, ZETA)
    assert np.any(np.abs(t / ts - np.round(t / ts)) > 0.05)  # really off the grid
    unshaped = _residual_ratio(None)
    shaper = InputShaper(a, t, ts, wn=WN, zeta=ZETA)
    exact = _residual_ratio(shaper)
    naive = _residual_ratio(InputShaper(a, np.round(t / ts) * ts, ts))
    assert exact / unshaped < 1e-6
    if design is zv_shaper:
        assert naive / unshaped > 0.10
    else:
        assert naive / unshaped > 1e3 * exact / unshaped
    # the taps' own robustness curve is zero at the design point too
    v = residual_vibration(shaper.coefficients, shaper.tap_times, WN, ZETA)
    assert v < 1e-12


def test_input_shaper_exact_at_10khz_with_sparse_taps():
    ts = 1e-4
    a, t = zvd_shaper(WN, ZETA)
    shaper = InputShaper(a, t, ts, wn=WN, zeta=ZETA)
    assert np.count_nonzero(shaper.coefficients) <= 2 * a.size  # two samples per impulse
    assert _residual_ratio(shaper, ts=ts, oversample=4) / _residual_ratio(None, ts, 4) < 1e-6


def test_input_shaper_unit_dc_gain_and_step_process_identity():
    a, t = zvd_shaper(WN, ZETA)
    sh = InputShaper(a, t, 1e-3, wn=WN, zeta=ZETA)
    assert np.sum(sh.coefficients) == pytest.approx(1.0, abs=1e-14)
    assert sh.process(np.full(20, 2e-6))[-1] == pytest.approx(2e-6, rel=1e-13)
    rng = np.random.default_rng(3)
    x = rng.normal(size=300) * 1e-5
    sh.reset()
    stepped = np.array([sh.step(v) for v in x])
    sh.reset()
    chunks = np.concatenate([sh.process(x[:2]), sh.process(x[2:150]), sh.process(x[150:])])
    assert np.max(np.abs(stepped - chunks)) <= 1e-12 * np.max(np.abs(stepped))
    sh.set_steady_state(1e-6)
    assert sh.step(1e-6) == pytest.approx(1e-6, rel=1e-13)


def test_input_shaper_on_grid_uses_impulses_as_taps():
    ts = 1e-4
    a = np.array([0.25, 0.5, 0.25])
    sh = InputShaper(a, [0.0, 3 * ts, 6 * ts], ts)
    expected = np.zeros(7)
    expected[[0, 3, 6]] = a
    assert np.array_equal(sh.coefficients, expected)
    assert sh.duration == pytest.approx(6 * ts)


def test_input_shaper_params_and_errors():
    a, t = zv_shaper(WN, ZETA)
    sh = InputShaper(a, t, 1e-3, wn=WN, zeta=ZETA)
    sh2 = InputShaper.from_params(sh.to_params())
    assert np.array_equal(sh.coefficients, sh2.coefficients)
    with pytest.raises(ValueError, match="wn"):
        InputShaper(a, t, 1e-3)
    with pytest.raises(ValueError, match="sample_period"):
        InputShaper(a, t, 0.0, wn=WN, zeta=ZETA)
    with pytest.raises(ValueError, match="times"):
        InputShaper([0.5, 0.5], [1e-3, 0.0], 1e-3)


def test_two_mode_shaper_cancels_both_sampled_modes_and_one_mode_does_not():
    from piezo_openloop.core.shaping import shaper_modes, streaming_shaper

    ts = 1.0 / 3322.0  # impulse times off the grid for both modes
    w1, z1, w2, z2 = 2 * np.pi * 107.0, 0.009, 2 * np.pi * 222.0, 0.005
    one = {"type": "zv", "wn": w1, "zeta": z1}
    two = {**one, "wn2": w2, "zeta2": z2}
    assert len(shaper_modes(one)) == 1 and shaper_modes(two)[1]["wn"] == w2
    a, t = shaper_from_params(two)  # the continuous design: the product of two ZVs
    assert a.size == 4 and np.isclose(a.sum(), 1.0)
    half = [np.pi / (w * np.sqrt(1 - z**2)) for w, z in ((w1, z1), (w2, z2))]
    assert t[-1] == pytest.approx(sum(half))
    for w, z in ((w1, z1), (w2, z2)):
        assert residual_vibration(a, t, w, z) < 1e-9
    sh2, sh1 = streaming_shaper(two, ts), streaming_shaper(one, ts)
    u = np.ones(600)
    x = sh2.process(u)
    sh2.reset()
    assert np.allclose([sh2.step(v) for v in u], x)  # step == process
    assert x[-1] == pytest.approx(1.0)
    # the discrete taps cancel both sampled modes; the one-mode shaper leaves the second
    v2 = residual_vibration(sh2.coefficients, sh2.tap_times, w2, z2)
    v1 = residual_vibration(sh1.coefficients, sh1.tap_times, w2, z2)
    assert v2 < 1e-9 and v1 > 0.3
    assert residual_vibration(sh2.coefficients, sh2.tap_times, w1, z1) < 1e-9
    with pytest.raises(ValueError, match="zeta2"):
        shaper_from_params({**one, "wn2": w2})


def test_lag_inverse_in_the_shaper_undoes_the_sampled_amplifier_lag():
    from scipy.signal import lfilter

    from piezo_openloop.core.shaping import lag_inverse_taps, streaming_shaper

    ts, tau = 1.0 / 2000.0, 1.2e-3  # a lag of 2.4 samples
    p = np.exp(-ts / tau)
    lead = lag_inverse_taps(tau, ts)
    assert lead.sum() == pytest.approx(1.0) and lead[0] == pytest.approx(1 / (1 - p))
    rng = np.random.default_rng(3)
    r = np.cumsum(rng.normal(size=400))
    sh = streaming_shaper({"type": "none", "lag_s": tau}, ts)
    x = sh.process(r)
    # the ZOH lag (1 - p) / (1 - p z^-1) after the lead gives the reference back
    assert np.allclose(lfilter([1 - p], [1, -p], x), r, atol=1e-9 * np.abs(r).max())
    assert not np.allclose(x, r)
    # with a mode: the lead convolved into the ZV's taps, the mode still cancelled
    w, z = 2 * np.pi * 150.0, 0.02
    zv = streaming_shaper({"type": "zv", "wn": w, "zeta": z}, ts)
    both = streaming_shaper({"type": "zv", "wn": w, "zeta": z, "lag_s": tau}, ts)
    assert np.allclose(both.coefficients, np.convolve(lead, zv.coefficients))
    assert residual_vibration(both.coefficients, both.tap_times, w, z) < 1e-9
    assert np.array_equal(streaming_shaper({"type": "none"}, ts).coefficients, [1.0])
    with pytest.raises(ValueError, match="lag_s"):
        lag_inverse_taps(-1e-3, ts)
