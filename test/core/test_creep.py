"""Creep (docs/models.md s.3): log model, streaming kernels, identification, compensators."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.creep import (
    KelvinVoigtCreep,
    LinearCreepCompensator,
    LogCreepCompensator,
    LogCreepKernel,
    LogDecadesKernel,
    creep_compensator_from_params,
    fit_log_creep_compensator,
    identify_linear_creep,
    identify_log_creep,
    kernel_approximation_error,
    log_creep_response,
    log_creep_step,
)
from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.core.metrics import creep_drift
from piezo_openloop.params.files import dump_params, load_params

D0, LAM, T0 = 30e-6, 0.0419, 0.05


def _assert_step_equals_process(block, x):
    block.reset()
    stepped = np.array([block.step(v) for v in x])
    block.reset()
    k = len(x) // 3
    chunks = np.concatenate(
        [block.process(x[:k]), block.process(x[k : k + 1]), block.process(x[k + 1 :])]
    )
    assert np.max(np.abs(stepped - chunks)) <= 1e-12 * np.max(np.abs(stepped))


# --- logarithmic model -------------------------------------------------------------------


def test_bimorph_figure_5p5_um_over_1200_s():
    d = log_creep_step([T0, 1200.0], D0, LAM, T0)
    assert d[0] == D0
    assert d[1] - d[0] == pytest.approx(30e-6 * 0.0419 * np.log10(24000), rel=1e-12)
    assert d[1] - d[0] == pytest.approx(5.5e-6, abs=0.01e-6)
    assert list(log_creep_step([-1.0, 0.0, 0.02], D0, LAM, T0)) == [0.0, D0, D0]


def test_log_creep_response_superposes_steps():
    t = np.arange(0, 100, 0.01)
    u = np.where(t >= 10, 2.0, 1.0)  # step of 1 at t = 0, another of 1 at t = 10
    y = log_creep_response(t, u, gain=1e-6, lam=LAM)
    expected = log_creep_step(t, 1e-6, LAM) + log_creep_step(t - 10.0, 1e-6, LAM)
    assert np.max(np.abs(y - expected)) < 1e-18


def test_identify_log_creep_recovers_noisy_bimorph_step():
    rng = np.random.default_rng(11)
    fs = 100.0
    t = np.arange(-5, 1200, 1 / fs)
    y = 0.4e-6 + log_creep_step(t, D0, LAM) + rng.normal(0, 0.1e-6, t.size)
    d0, lam, fit = identify_log_creep(t, y, t_step=0.0)
    assert d0 == pytest.approx(D0, rel=2e-3)
    assert lam == pytest.approx(LAM, rel=0.02)
    assert 80.0 < fit < 100.0
    d0w, lamw, _ = identify_log_creep(t, y, 0.0, weighting="log_time")
    assert d0w == pytest.approx(D0, rel=5e-3)
    assert lamw == pytest.approx(LAM, rel=0.05)
    with pytest.raises(ValueError, match="weighting"):
        identify_log_creep(t, y, 0.0, weighting="cubic")
    with pytest.raises(ValueError, match="t"):
        identify_log_creep(t[:10], y[:10], t_step=0.0)


# --- streaming kernels -------------------------------------------------------------------


def test_kernel_approximation_error_below_one_percent():
    assert kernel_approximation_error() < 0.01
    assert kernel_approximation_error(sample_period=1e-3) < 0.01
    assert kernel_approximation_error(sample_period=0.03) < 0.01  # t0 not a multiple of Ts
    # a coarse bank is visibly worse: the figure measures something
    assert kernel_approximation_error(per_decade=0.5) > kernel_approximation_error()


@pytest.mark.parametrize("ts", [1e-2, 0.05])
def test_log_creep_kernel_follows_the_log_model(ts):
    kern = LogCreepKernel(D0, LAM, ts)
    t = np.arange(0, 2000, ts)
    y = kern.process(np.ones(t.size))
    exact = log_creep_step(t, D0, LAM)
    creep = D0 * LAM * np.log10(2000 / T0)
    assert np.max(np.abs(y - exact)) < 0.01 * creep
    assert np.all(y[t < T0 - 1e-12] == D0)  # the t0 value before t0, exactly
    assert creep_drift(t, y, 0.0, t_end=1200.0) == pytest.approx(5.5e-6, abs=0.02e-6)


def test_log_creep_kernel_superposition_matches_offline_response():
    ts = 0.05
    t = np.arange(0, 300, ts)
    u = np.select([t < 50, t < 120], [1.0, 3.0], 2.0)
    y = LogCreepKernel(1e-6, LAM, ts).process(u)
    ref = log_creep_response(t, u, 1e-6, LAM)
    assert np.max(np.abs(y - ref)) < 0.01 * 1e-6 * 3 * LAM * np.log10(300 / T0)


def test_kernels_step_equals_process_and_params():
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.normal(size=400)) * 1e-7
    kern = LogCreepKernel(1.2, LAM, 1e-3)
    _assert_step_equals_process(kern, x)
    _assert_step_equals_process(LogDecadesKernel(1e-3, scale=0.3), x)
    kv = KelvinVoigtCreep(0.8, [0.1, 0.05, 0.02], [0.5, 20.0, 400.0], 0.01)
    _assert_step_equals_process(kv, x)
    kern2 = LogCreepKernel.from_params(kern.to_params())
    kern.reset()
    assert np.array_equal(kern.process(x), kern2.process(x))


def test_kelvin_voigt_sampled_step_is_exact():
    kv = KelvinVoigtCreep(0.8, [0.1, 0.05], [0.5, 20.0], 0.01)
    t = np.arange(5000) * 0.01
    assert np.max(np.abs(kv.process(np.ones(t.size)) - kv.step_response(t))) < 1e-14
    assert kv.dc_gain() == pytest.approx(0.95)
    with pytest.raises(ValueError, match="time_constants"):
        KelvinVoigtCreep(1.0, [0.1], [-1.0], 0.01)


# --- linear creep: identification and the cantilever compensator ---------------------------


def test_identify_linear_creep_from_drift_part():
    ts = 0.05
    true = KelvinVoigtCreep(0.6, [0.25, 0.15], [3.0, 80.0], ts)
    t = np.arange(0, 600, ts)
    u = np.where(t >= 10, 20e-6, 0.0)
    rng = np.random.default_rng(5)
    y = true.process(u) + rng.normal(0, 20e-9, t.size)
    model, fit = identify_linear_creep(t, u, y, n_elements=2, sample_period=0.01)
    assert model.sample_period == 0.01
    assert model.static_gain == pytest.approx(0.6, rel=0.01)
    assert model.dc_gain() == pytest.approx(1.0, rel=0.002)
    assert model.time_constants == pytest.approx([3.0, 80.0], rel=0.05)
    assert fit > 95.0
    with pytest.raises(ValueError, match="n_elements"):
        identify_linear_creep(t, u, y, n_elements=0)


def _staircase_plus_sine(t):
    return 10e-6 * np.floor(t / 20.0) % 40e-6 + 2e-6 * np.sin(2 * np.pi * 0.3 * t)


@pytest.mark.parametrize("kind", ["kelvin_voigt", "transfer_function", "log_kernel"])
def test_linear_creep_compensator_makes_plant_track_exactly(kind):
    ts = 0.05
    if kind == "kelvin_voigt":
        plant = KelvinVoigtCreep(0.6, [0.25, 0.15], [3.0, 80.0], ts)
        comp = LinearCreepCompensator.from_model(plant)
        plant_block = plant
    elif kind == "transfer_function":
        # ARMAX-like 3rd-order strictly proper Gcr (cantilever paper: 3rd order at 50 ms)
        gcr_b = [0.0, 0.02, -0.015, 0.003]
        gcr_a = np.poly([0.99, 0.95, 0.6])
        comp = LinearCreepCompensator(0.9, DiscreteTransferFunction(gcr_b, gcr_a))
        plant_block = DiscreteTransferFunction(np.polyadd(0.9 * gcr_a, gcr_b), gcr_a)
    else:
        plant_block = LogCreepKernel(1.02, LAM, ts)
        comp = LinearCreepCompensator.from_model(plant_block)
    t = np.arange(0, 200, ts)
    ref = _staircase_plus_sine(t)
    y = plant_block.process(comp.process(ref))
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    comp2 = creep_compensator_from_params(comp.to_params())
    comp.reset()
    assert np.max(np.abs(comp2.process(ref) - comp.process(ref))) == 0.0


def test_linear_creep_compensator_bad_arguments():
    with pytest.raises(ValueError, match="a"):
        LinearCreepCompensator(0.0, KelvinVoigtCreep(0.0, [0.1], [1.0], 0.01))
    with pytest.raises(ValueError, match="gcr"):
        LinearCreepCompensator(1.0, object())  # type: ignore[arg-type]


# --- the bimorph log creep compensator ---------------------------------------------------

TS_HOLD = 0.05
T_HOLD = np.arange(0, 1200 + TS_HOLD / 2, TS_HOLD)


@pytest.fixture(scope="module")
def plant_and_hold_records():
    """A log-creep plant (m -> m after the hysteresis inverse) and PID-like hold records.

    The perfect closed loop is emulated by the exact inverse of the plant (the cantilever
    compensator on the true model): u(t) that keeps y = d, plus 20 nm of noise.
    """
    plant = LogCreepKernel(1.03, LAM, TS_HOLD)
    holder = LinearCreepCompensator.from_model(plant)
    unit = holder.process(np.ones(T_HOLD.size))  # linear plant: scale per target
    targets = np.arange(6, 121, 6) * 1e-6
    rng = np.random.default_rng(9)
    records = [(T_HOLD, d * unit + rng.normal(0, 20e-9, T_HOLD.size)) for d in targets]
    return plant, targets, records


def test_log_creep_compensator_cuts_creep_more_than_tenfold(plant_and_hold_records):
    plant, targets, records = plant_and_hold_records
    comp, table = fit_log_creep_compensator(targets, records)
    assert comp.sample_period == pytest.approx(TS_HOLD)
    assert table.shape == (targets.size, 4)
    assert np.all(table[:, 2] > 0)  # the drive decays: lam_u > 0
    ref = np.full(T_HOLD.size, 30e-6)
    plant.reset()
    drift_open = creep_drift(T_HOLD, plant.process(ref), 0.0)
    plant.reset()
    y = plant.process(comp.process(ref))
    drift_comp = creep_drift(T_HOLD, y, 0.0)
    assert drift_open == pytest.approx(1.03 * 5.5e-6, rel=0.01)
    assert abs(drift_comp) < drift_open / 10
    assert np.max(np.abs(y - 30e-6)) < 0.5e-6


def test_log_creep_compensator_single_step_is_the_hold_law():
    ts = 0.01
    comp = LogCreepCompensator([0.01, 0.98, 0.0], [0.035], ts)  # u0(0) = 0 so g(0) = 0
    d = 30e-6
    t = np.arange(0, 1500, ts)
    out = comp.process(np.full(t.size, d))
    u0 = comp.u0(d)
    assert np.all(out[t < T0 - 1e-12] == u0)  # t0 value before t0 after the increment
    law = u0 * (1 - 0.035 * np.log10(np.maximum(t, T0) / T0))
    assert np.max(np.abs(out - law)) < 0.01 * u0 * 0.035 * np.log10(1500 / T0)


def test_log_creep_compensator_superposition_over_increments():
    ts = 0.05
    lam_u = [-200.0, 0.04]  # lam_u(d) = 0.04 - 200 d
    comp = LogCreepCompensator([1.0, 0.0], lam_u, ts)
    t = np.arange(0, 400, ts)
    ref = np.select([t < 100, t < 250], [10e-6, 30e-6], 20e-6)
    out = comp.process(ref)
    g = ref * np.polyval(lam_u, ref)  # g(d) = u0 lam_u
    acc = np.zeros(t.size)
    for j in np.flatnonzero(np.diff(g, prepend=0.0)):
        dg = g[j] - (g[j - 1] if j else 0.0)
        acc[j:] += dg * np.log10(np.maximum(t[j:] - t[j], T0) / T0)
    expected = ref - acc
    assert np.max(np.abs(out - expected)) < 0.01 * np.max(np.abs(acc))
    _assert_step_equals_process(comp, ref[:500])


def test_log_creep_compensator_params_are_ros_valid(tmp_path):
    comp = LogCreepCompensator([0.01, 0.98, 0.0], [50.0, 0.035], 0.001, per_decade=2.0)
    path = tmp_path / "creep.yaml"
    dump_params({"creep": comp.to_params()}, path)
    comp2 = creep_compensator_from_params(load_params(path)["creep"])
    x = np.linspace(0, 30e-6, 100)
    assert np.array_equal(comp.process(x), comp2.process(x))
    with pytest.raises(ValueError, match="type"):
        creep_compensator_from_params({"type": "quadratic"})


def test_fit_log_creep_compensator_bad_arguments(plant_and_hold_records):
    _, targets, records = plant_and_hold_records
    with pytest.raises(ValueError, match="hold_records"):
        fit_log_creep_compensator(targets[:3], records, TS_HOLD)
    with pytest.raises(ValueError, match="u0_degree"):
        fit_log_creep_compensator(targets[:2], records[:2], TS_HOLD, u0_degree=2)
