"""The composed Plant: contract, determinism, configuration, and one-effect switches."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from piezo_openloop.params.files import dump_params, load_params
from piezo_openloop.plant import Plant, load_plant, preset_names

RNG = np.random.default_rng(0)
CMD = np.clip(np.cumsum(RNG.normal(0, 3.0, 400)) + 30.0, -100, 100)  # V, reversals

BASE = {
    "sample_rate_hz": 1000.0,
    "plant": {
        "electronics": {"amplifier_gain": 10.0},
        "hysteresis": {"model": "linear", "linear_gain_m_per_v": 1e-6},
    },
}


def _with(**sections: dict) -> dict:
    params = copy.deepcopy(BASE)
    for name, values in sections.items():
        if name in params["plant"] and isinstance(values, dict):
            params["plant"][name].update(values)
        else:
            params["plant"][name] = values
    return params


def _true(params: dict, cmd: np.ndarray = CMD) -> np.ndarray:
    return Plant.from_params(params, seed=1).simulate(cmd)["displacement"]


@pytest.mark.parametrize("name", preset_names())
@pytest.mark.parametrize("substeps", [1, 3])
def test_preset_step_equals_process_and_is_deterministic(name: str, substeps: int) -> None:
    params = load_plant(name, sample_rate_hz=2000.0).to_params()
    params["plant"]["substeps"] = substeps
    params["plant"]["thermal"].update(
        {"profile": "sine", "sine_amplitude_c": 3.0, "sine_period_s": 0.1}
    )
    params["plant"]["sensor"]["resolution_m"] = 0.0  # compare unrounded values
    a = Plant.from_params(params, seed=42)
    stepped = np.array([a.step(float(u)) for u in CMD])
    state = (a.displacement, a.voltage, a.temperature, a.time)
    b = Plant.from_params(params, seed=42)
    batched = np.concatenate([b.process(CMD[:123]), b.process(CMD[123:])])
    scale = np.max(np.abs(stepped))
    assert np.max(np.abs(stepped - batched)) <= 1e-12 * scale
    assert (b.displacement, b.voltage, b.temperature, b.time) == pytest.approx(state, rel=1e-12)
    c = Plant.from_params(params, seed=42)
    assert np.array_equal(c.process(CMD), Plant.from_params(params, seed=42).process(CMD))
    assert not np.array_equal(c.process(CMD), Plant.from_params(params, seed=43).process(CMD))


def test_pi_plant_with_every_effect_step_equals_process() -> None:
    params = load_plant("bimorph", sample_rate_hz=500.0).to_params()
    params["plant"]["hysteresis"].update({"model": "pi", "output_quadratic_per_m": 500.0})
    params["plant"]["hysteresis"]["pi"] = {
        "thresholds_v": [0.0, 10.0, 30.0],
        "weights_m_per_v": [1e-6, 0.2e-6, 0.1e-6],
        "offset_m": 0.0,
        "deadzone_thresholds_m": [0.0, 2e-5],
        "deadzone_weights": [1.0, 0.3],
    }
    params["plant"]["creep"]["drive"] = "voltage"
    params["plant"]["sensor"].update({"resolution_m": 0.0, "delay_samples": 2})
    a, b = Plant.from_params(params, seed=9), Plant.from_params(params, seed=9)
    stepped = np.array([a.step(float(u)) for u in CMD])
    batched = b.process(CMD)
    assert np.max(np.abs(stepped - batched)) <= 1e-12 * np.max(np.abs(stepped))


def test_reset_restarts_the_run_bit_for_bit() -> None:
    plant = load_plant("bimorph", seed=3)
    first = plant.process(CMD)
    plant.reset()
    assert np.array_equal(plant.process(CMD), first)


def test_all_effects_off_is_memoryless_gain() -> None:
    y = Plant.from_params(BASE, seed=0).process(CMD)
    assert y == pytest.approx(1e-6 * CMD, rel=1e-12)


def test_time_delay_only() -> None:
    y0 = _true(BASE)
    meas = Plant.from_params(_with(sensor={"delay_samples": 3}), seed=0).process(CMD)
    assert meas[3:] == pytest.approx(y0[:-3], rel=1e-12)
    assert meas[:3].tolist() == [0.0, 0.0, 0.0]


def test_static_gain_change_only() -> None:
    assert _true(_with(gain_scale=0.9)) == pytest.approx(0.9 * _true(BASE), rel=1e-12)


def test_saturation_only() -> None:
    p = _with(electronics={"saturation_enabled": True, "output_min_v": 0.0, "output_max_v": 40.0})
    plant = Plant.from_params(p, seed=0)
    y = plant.simulate(CMD)
    assert y["voltage"].max() == pytest.approx(40.0)
    assert y["displacement"] == pytest.approx(1e-6 * np.clip(CMD, 0, 40), rel=1e-12)


def test_rate_dependence_only_is_a_lag_without_resonance() -> None:
    p = _with(electronics={"bandwidth_hz": 50.0})
    step = _true(p, np.full(200, 10.0))
    assert np.all(np.diff(step) >= 0) and step.max() <= 10e-6 * (1 + 1e-12)
    assert step[0] < 0.5 * 10e-6 and step[-1] == pytest.approx(10e-6, rel=1e-6)


def test_vibration_only() -> None:
    p = _with(
        mechanics={
            "enabled": True,
            "natural_frequency_hz": [100.0],
            "damping_ratio": [0.05],
            "modal_gain": [1.0],
        }
    )
    step = _true(p, np.full(300, 10.0))
    assert step.max() > 1.5 * 10e-6  # overshoot of a lightly damped mode
    assert _true(BASE, np.full(300, 10.0)).max() == pytest.approx(10e-6)


def test_creep_only() -> None:
    p = _with(creep={"enabled": True, "lambda_per_decade": 0.05})
    p["sample_rate_hz"] = 10.0
    y = _true(p, np.full(1000, 10.0))  # 100 s hold
    assert y[-1] / y[0] - 1 == pytest.approx(0.05 * np.log10(100 / 0.1), rel=0.05)
    assert np.all(np.diff(y) >= 0)


def test_creep_voltage_drive() -> None:
    p = _with(
        creep={
            "enabled": True,
            "lambda_per_decade": 0.05,
            "drive": "voltage",
            "voltage_gain_m_per_v": 1e-6,
        }
    )
    p["sample_rate_hz"] = 10.0
    y = _true(p, np.full(1000, 10.0))
    assert y[-1] - y[0] == pytest.approx(10e-6 * 0.05 * np.log10(100 / 0.1), rel=0.05)


def test_hysteresis_and_its_asymmetry_switch_independently() -> None:
    tri = np.concatenate([np.linspace(0, 80, 200), np.linspace(80, 0, 200)])
    hyst = {
        "model": "bouc_wen",
        "bouc_wen": {
            "a_per_v": 0.02,
            "beta_per_v": 0.01,
            "gamma_per_v": 0.01,
            "kv_n_per_v": 1.5e-3,
            "kh_n": 0.02,
            "stiffness_n_per_m": 1000.0,
        },
    }
    with_loop = _true(_with(hysteresis=hyst), tri)
    assert np.max(np.abs(with_loop[150] - with_loop[249])) > 1e-6  # branches differ
    off = copy.deepcopy(hyst) | {"enabled": False, "linear_gain_m_per_v": 1e-6}
    assert _true(_with(hysteresis=off), tri) == pytest.approx(1e-6 * tri, rel=1e-12)
    asym = _true(_with(hysteresis=hyst | {"output_quadratic_per_m": 2000.0}), tri)
    assert asym == pytest.approx(with_loop + 2000.0 * with_loop**2, rel=1e-12)


@pytest.mark.parametrize(
    ("profile", "extra"),
    [
        ("ramp", {"ramp_c_per_s": 30.0, "ramp_duration_s": 0.2}),
        ("sine", {"sine_amplitude_c": 5.0, "sine_period_s": 0.2}),
        ("steps", {"step_times_s": [0.1, 0.3], "step_values_c": [30.0, 18.0]}),
    ],
)
def test_thermal_drift_only_follows_the_exposed_temperature(profile: str, extra: dict) -> None:
    th = {
        "enabled": True,
        "reference_c": 22.0,
        "ambient_c": 22.0,
        "gain_per_k": -0.003,
        "offset_m_per_k": 2e-8,
        "profile": profile,
    } | extra
    plant = Plant.from_params(_with(thermal=th), seed=0)
    temps = []
    ys = []
    for u in np.full(400, 20.0):
        ys.append(plant.step(u))
        temps.append(plant.temperature)
    temps = np.array(temps)
    dt = temps - 22.0
    assert np.ptp(temps) > 4.0
    assert np.array(ys) == pytest.approx(20e-6 * (1 - 0.003 * dt) + 2e-8 * dt, rel=1e-12)


def test_thermal_lag_and_creep_coefficient() -> None:
    th = {
        "enabled": True,
        "profile": "steps",
        "step_times_s": [0.0],
        "step_values_c": [32.0],
        "time_constant_s": 0.1,
        "creep_per_k": 0.02,
    }
    plant = Plant.from_params(_with(thermal=th), seed=0)
    temp = plant.simulate(np.zeros(300))["temperature"]
    assert temp[0] == pytest.approx(32.0)  # lag starts at equilibrium with T_amb(0)
    th["ambient_c"] = 22.0
    th["step_times_s"] = [0.05]
    temp = Plant.from_params(_with(thermal=th), seed=0).simulate(np.zeros(300))["temperature"]
    assert temp[49] == 22.0 and 22.0 < temp[100] < 32.0 and temp[-1] > 31.0
    cr = {"enabled": True, "lambda_per_decade": 0.05}
    hot = _with(creep=cr, thermal=th | {"step_times_s": [0.0], "time_constant_s": 0.0})
    cold = _with(creep=cr)
    hot["sample_rate_hz"] = cold["sample_rate_hz"] = 10.0
    drift_hot = np.ptp(_true(hot, np.full(500, 10.0)))
    drift_cold = np.ptp(_true(cold, np.full(500, 10.0)))
    assert drift_hot / drift_cold == pytest.approx(1.2, rel=0.02)


def test_params_round_trip_through_a_ros2_params_file(tmp_path) -> None:
    plant = load_plant("cantilever", seed=0)
    params = plant.to_params()
    path = tmp_path / "plant.yaml"
    dump_params(params, path)
    again = load_plant(path, seed=0)
    assert again.to_params() == params
    assert np.array_equal(
        again.process(CMD[:50]), load_plant("cantilever", seed=0).process(CMD[:50])
    )
    assert load_params(path)["plant"]["creep"]["lambda_per_decade"] == pytest.approx(0.09806)


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"creep": {"lamda_per_decade": 0.1}}, "plant.creep.lamda_per_decade"),
        ({"sensor": {"delay_samples": 1.5}}, "plant.sensor.delay_samples"),
        ({"hysteresis": {"model": "preisach"}}, "plant.hysteresis.model"),
        ({"thermal": {"enabled": True, "profile": "square"}}, "plant.thermal.profile"),
        ({"mechanics": {"enabled": "yes"}}, "plant.mechanics.enabled"),
        ({"substeps": 0}, "plant.substeps"),
    ],
)
def test_bad_config_raises_value_error_naming_the_parameter(patch: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        Plant.from_params(_with(**patch), seed=0)


def test_load_plant_errors() -> None:
    with pytest.raises(ValueError, match="unknown plant preset 'nope'"):
        load_plant("nope")
    with pytest.raises(ValueError, match="sample_rate_hz"):
        Plant.from_params({"plant": BASE["plant"]})
    with pytest.raises(ValueError, match="plant"):
        Plant.from_params({"sample_rate_hz": 1000.0})
