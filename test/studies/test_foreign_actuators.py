"""The foreign actuator family of issue 23 (``workflows/studies/foreign_actuators.py``):
its relay block is foreign_plants' Preisach, draws stay in their documented ranges, every
record starts at rest (0 displacement, the sensor reads the offset), rest is the nearest
rail when 0 V is outside the range, and the rate-dependent kind widens its loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piezo_openloop.workflows.studies.foreign_actuators import (
    GRID_LEVELS,
    KINDS,
    ForeignActuator,
    relay_output,
)
from piezo_openloop.workflows.studies.foreign_plants import preisach_output


def _draw(kind: str, seed: int = 0) -> ForeignActuator:
    rng = np.random.default_rng([1000, seed])
    while True:
        act = ForeignActuator.random(rng, (1000.0, 2000.0))
        if act.kind == kind:
            return act


def test_relays_equal_foreign_plants_preisach():
    rng = np.random.default_rng(1)
    v = rng.uniform(0, 1, 5000)  # longer than one block: the state carries over
    ab = np.sort(rng.uniform(0, 1, (300, 2)), axis=1)
    mu = rng.uniform(0, 1, 300)
    got = relay_output(v, v, ab[:, 1], ab[:, 0], mu)
    np.testing.assert_array_equal(got, preisach_output(v, ab[:, 1], ab[:, 0], mu))


def test_draws_stay_in_their_ranges():
    rng = np.random.default_rng([1000, 99])
    for _ in range(40):
        act = ForeignActuator.random(rng)
        truth = act.true_params()
        assert 1000.0 <= act.fs <= 10000.0 and act.kind in KINDS
        assert 20e-6 <= act.stroke_m <= 140e-6 and 1.0 <= act.amp_tau_samples <= 3.0
        assert 1 <= len(act.modes_hz) <= 3 and max(act.modes_hz) <= 0.4 * act.fs
        assert all(0.005 <= z <= 0.05 for z in act.zetas)
        assert abs(sum(act.shares) - 1) < 1e-12
        assert truth["below_fs8"] == [f < act.fs / 8 for f in act.modes_hz]
        assert 1e-6 <= abs(truth["sensor_offset_m"]) <= 5e-6
        assert truth["wn"] == pytest.approx(2 * np.pi * act.modes_hz[0])


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_starts_at_rest_and_the_sensor_adds_its_offset(kind):
    act = _draw(kind)
    v = np.r_[np.full(200, act.v_rest), np.linspace(act.v_rest, act.v_max, 800)]
    y = act.displacement(v)
    assert np.max(np.abs(y[:200])) < 1e-15
    assert 0.5 * act.stroke_m < y[-1] < 1.2 * act.stroke_m
    reading = act.respond(v, seed=1)
    assert abs(np.mean(reading[:200]) - act.sensor_offset_m) < 4 * act.noise_m
    assert not np.array_equal(reading, act.respond(v, seed=2))  # the noise has its seed


def test_rest_is_the_nearest_rail_when_zero_volts_is_outside():
    act = _draw("duhem")
    assert dataclasses.replace(act, v_min=10.0, v_max=100.0).v_rest == 10.0
    assert dataclasses.replace(act, v_min=-100.0, v_max=-10.0).v_rest == -10.0


def _loop_width(act: ForeignActuator, f_hz: float) -> float:
    """Max |rising - falling| of the normalised hysteresis output at equal input over the
    second period of a triangle 0.1 -> 0.9 at ``f_hz`` (sampled at the actuator's fs)."""
    n = round(act.fs / f_hz)
    x = 0.1 + 0.8 * (1 - np.abs(2 * (np.arange(2 * n) / n % 1) - 1))
    y = act._hysteresis(x)[n:]
    x = x[n:]
    half = n // 2
    grid = np.linspace(0.15, 0.85, 50)
    up = np.interp(grid, x[:half], y[:half])
    down = np.interp(grid, x[half:][::-1], y[half:][::-1])
    return float(np.max(np.abs(up - down)))


def test_rate_dependent_loops_widen_with_the_rate():
    """The hysteresis of the rate-dependent kind is wider at 5 Hz than at 0.2 Hz; without
    its rate term it is the same (rate-independent)."""
    act = _draw("rate_preisach")
    assert _loop_width(act, 5.0) > _loop_width(act, 0.2) + 0.005
    plain = dataclasses.replace(act, hyst={k: v for k, v in act.hyst.items() if k != "rate_s"})
    assert abs(_loop_width(plain, 5.0) - _loop_width(plain, 0.2)) < 1e-3


def test_asymmetric_branches_are_curved_differently():
    """Relays on the grid with a density of alpha - beta alone and no bend draw a loop whose
    falling branch is the rising one turned about the centre (as a PI loop); the rising and
    falling envelopes of the asymmetric kinds break that."""
    act = _draw("preisach")
    h = dict(act.hyst)
    mu = np.exp(-(((h["alpha"] - h["beta"]) / 0.3) ** 2))
    h.update(mu=(1 - h["reversible"]) * mu / mu.sum(), bend=0.0)
    sym = dataclasses.replace(act, hyst=h)
    asym = dataclasses.replace(act, hyst={**h, "c_rise": -0.2, "c_fall": 0.1})
    n = 4000
    x = 1 - np.abs(2 * (np.arange(2 * n) / n % 1) - 1)
    grid = (np.arange(GRID_LEVELS) + 0.5) / GRID_LEVELS  # between the relay levels

    def asymmetry(a: ForeignActuator) -> float:
        y = a._hysteresis(x)[n:]
        up = np.interp(grid, x[n : n + n // 2], y[: n // 2])
        down = np.interp(grid, x[n + n // 2 :][::-1], y[n // 2 :][::-1])
        return float(np.max(np.abs(up + down[::-1] - y.min() - y.max())))  # 0: point-symmetric

    assert asymmetry(sym) < 1e-9
    assert asymmetry(asym) > 0.02
