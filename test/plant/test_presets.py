"""The presets reproduce the published numbers they are tuned to (within 15 %).

Each test repeats the paper's experiment on the simulated plant: triangles, step holds,
steps, sine sweeps.  Long holds run at a coarse sample rate (the plant is exact in
continuous time, so the sample rate does not change the physics).
"""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.phs import reduced_phs_transfer_function
from piezo_openloop.params.files import load_params
from piezo_openloop.plant import Plant, load_plant, preset_names, preset_path
from piezo_openloop.plant.mechanics import modal_parameters_from_mass_spring_damper

REL = 0.15
UM = 1e-6


def _plant(name: str, fs: float | None = None, **overrides: dict) -> Plant:
    params = load_params(preset_path(name))
    for section, values in overrides.items():
        params["plant"][section].update(values)
    return Plant.from_params(params, seed=7, sample_rate_hz=fs)


def _triangle(peak: float, period: float, n_cycles: int, fs: float) -> np.ndarray:
    t = np.arange(round(period * n_cycles * fs)) / fs
    phase = (t / period) % 1.0
    return peak * (1.0 - np.abs(2.0 * phase - 1.0))


def _log_law_fit(t: np.ndarray, y: np.ndarray, t0: float = 0.05) -> tuple[float, float]:
    """Least-squares d0, lam of d0 (1 + lam log10(t / t0)) (bimorph paper eq. 12)."""
    basis = np.column_stack([np.ones_like(t), np.log10(t / t0)])
    (d0, d0_lam), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(d0), float(d0_lam / d0)


def _settling_time(y: np.ndarray, fs: float, band: float = 0.02) -> float:
    final = y[-1]
    outside = np.nonzero(np.abs(y - final) > band * abs(final))[0]
    return (outside[-1] + 1) / fs if outside.size else 0.0


def _fundamental_amplitude(y: np.ndarray, f: float, fs: float) -> float:
    t = np.arange(y.size) / fs
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(np.hypot(a, b))


def test_every_preset_is_a_ros2_params_file_that_loads() -> None:
    names = preset_names()
    assert {"bimorph", "cantilever", "thesis_bw", "thesis_phs"} <= set(names)
    for name in names:
        params = load_params(preset_path(name))
        assert set(params) == {"sample_rate_hz", "plant"}
        plant = load_plant(name, seed=0, sample_rate_hz=100.0)
        assert plant.sample_rate_hz == 100.0
        assert np.all(np.isfinite(plant.process(np.linspace(0.0, 2.0, 50))))


# ---------------------------------------------------------------- bimorph paper
def test_bimorph_triangles_peak_and_uncompensated_error() -> None:
    fs = 1000.0
    plant = _plant("bimorph", fs)
    v = _triangle(90.0, 10.0, 2, fs)
    y = plant.simulate(v)["displacement"]
    cyc = slice(v.size // 2, None)  # second cycle
    vv, yy = v[cyc], y[cyc]
    assert yy.max() == pytest.approx(120 * UM, rel=REL)
    i0, i1 = np.argmin(vv), np.argmax(vv)
    line = yy[i0] + (vv - vv[i0]) * (yy[i1] - yy[i0]) / (vv[i1] - vv[i0])
    err = yy - line
    assert err.min() == pytest.approx(-9.07 * UM, rel=REL)
    assert err.max() == pytest.approx(9.46 * UM, rel=REL)


def test_bimorph_creep_30v_step_1200s() -> None:
    fs = 20.0
    plant = _plant("bimorph", fs)
    y = plant.process(np.full(int(1200 * fs), 30.0))
    t = (np.arange(y.size) + 1) / fs
    use = t >= 0.5
    d0, lam = _log_law_fit(t[use], y[use])
    assert d0 == pytest.approx(30 * UM, rel=REL)
    assert lam == pytest.approx(0.0419, rel=REL)
    assert d0 * lam * np.log10(1200 / 0.05) == pytest.approx(5.5 * UM, rel=REL)


def test_bimorph_oscillation_dies_within_50ms() -> None:
    fs = 1000.0
    plant = _plant("bimorph", fs, creep={"enabled": False})
    y = plant.simulate(np.full(500, 30.0))["displacement"]
    assert _settling_time(y, fs) == pytest.approx(0.050, rel=REL)
    assert y.max() > 1.3 * y[-1]  # a lightly damped mode: clear ringing first


# ---------------------------------------------------------------- cantilever paper
def test_cantilever_hysteresis_20_percent_at_20um() -> None:
    fs = 1000.0
    plant = _plant("cantilever", fs)
    t = np.arange(int(30 * fs)) / fs
    v = 40.0 * np.sin(2 * np.pi * 0.1 * t)
    y = plant.simulate(v)["displacement"]
    sel = t >= 12.5
    vv, yy = v[sel], y[sel]
    rising = np.gradient(vv) > 0
    grid = np.linspace(-39.0, 39.0, 157)
    order_r = np.argsort(vv[rising])
    order_f = np.argsort(vv[~rising])
    y_r = np.interp(grid, vv[rising][order_r], yy[rising][order_r])
    y_f = np.interp(grid, vv[~rising][order_f], yy[~rising][order_f])
    span = yy.max() - yy.min()
    assert span / 2 == pytest.approx(20 * UM, rel=REL)
    assert np.max(np.abs(y_f - y_r)) / span == pytest.approx(0.20, rel=REL)


def test_cantilever_creep_40_percent_over_600s() -> None:
    fs = 20.0
    plant = _plant("cantilever", fs)
    y = plant.process(np.full(int(600 * fs), 40.0))
    t = (np.arange(y.size) + 1) / fs
    use = t >= 0.5
    d0, lam = _log_law_fit(t[use], y[use])
    assert lam * np.log10(600 / 0.05) == pytest.approx(0.40, rel=REL)
    assert d0 > 0


def test_cantilever_step_overshoot_settling_and_resonance() -> None:
    fs = 10000.0
    plant = _plant("cantilever", fs, creep={"enabled": False})
    y = plant.simulate(np.full(int(0.5 * fs), 40.0))["displacement"]
    overshoot = (y.max() - y[-1]) / y[-1]
    assert overshoot == pytest.approx(0.625, rel=REL)
    assert _settling_time(y, fs) > 0.065
    # harmonic response: fundamental amplitude near the mode versus at 5 Hz
    n = int(0.4 * fs)

    def amplitude(f: float) -> float:
        plant.reset()
        t = np.arange(n) / fs
        yy = plant.simulate(5.0 * np.sin(2 * np.pi * f * t))["displacement"]
        return _fundamental_amplitude(yy[n // 2 :], f, fs)

    peak = max(amplitude(f) for f in np.arange(468.0, 481.0, 1.5))
    assert 20 * np.log10(peak / amplitude(5.0)) > 20.0


# ---------------------------------------------------------------- thesis presets
def test_thesis_presets_carry_the_identified_models() -> None:
    bw = load_params(preset_path("thesis_bw"))["plant"]
    f, zeta = modal_parameters_from_mass_spring_damper(9.4023e-4, 24579.0, 5.2)
    assert bw["mechanics"]["natural_frequency_hz"][0] == pytest.approx(f, rel=1e-5)
    assert bw["mechanics"]["damping_ratio"][0] == pytest.approx(zeta, rel=1e-5)
    assert bw["electronics"]["output_max_v"] == 150.0
    num, den = reduced_phs_transfer_function(load_params(preset_path("thesis_phs")))
    assert num[0] == pytest.approx(45.64, rel=1e-3)
    assert den[1] == pytest.approx(22017, rel=1e-3)
    assert den[2] == pytest.approx(2.422e7, rel=1e-3)


def test_thesis_drive_limit_150v() -> None:
    for name in ("thesis_bw", "thesis_phs"):
        plant = load_plant(name, seed=0, sample_rate_hz=1000.0)
        plant.process(np.full(50, 198.0))
        assert plant.voltage == pytest.approx(150.0)
