"""Plant elements: the streaming contract (step == process), and each element's maths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from piezo_openloop.core.creep import KelvinVoigtCreep, log_creep_kelvin_voigt_fit
from piezo_openloop.plant import (
    Amplifier,
    BoucWenHysteresis,
    Dac,
    DisplacementSensor,
    ModalMechanics,
    PortHamiltonianActuator,
    QuadraticMap,
    StaticPrandtlIshlinskii,
    bouc_wen_update,
)
from piezo_openloop.plant.config import DEFAULTS
from piezo_openloop.plant.discretise import shape_hold

RNG = np.random.default_rng(3)
WALK = np.cumsum(RNG.normal(0, 4.0, 600))  # random reversals, volts


def _blocks():
    bw = DEFAULTS["hysteresis"]["bouc_wen"]
    phs = dict(DEFAULTS["hysteresis"]["phs"])
    phs.pop("refine_levels")
    return [
        Dac(16, 10.0),
        Amplifier(15.0, 1e-3, 1000.0, True, -30.0, 150.0),
        BoucWenHysteresis(**bw),
        StaticPrandtlIshlinskii(
            [0.0, 5.0, 20.0], [1e-6, 0.3e-6, 0.2e-6], 0.0, [0.0, 5e-6], [1.0, 0.4]
        ),
        QuadraticMap(300.0),
        KelvinVoigtCreep.log_law(0.04, 1e-3),
        ModalMechanics([500.0, 2000.0], [0.03, 0.1], [0.9, 0.1], 1e-3, 1.6e-4),
        PortHamiltonianActuator(phs, 1e-3, 1.6e-4, 4),
        DisplacementSensor(3e-8, 1e-8, 3, 1e-7, seed=11),
    ]


@pytest.mark.parametrize("block", _blocks(), ids=lambda b: type(b).__name__)
def test_step_equals_process_and_reset_restarts(block) -> None:
    u = WALK if not isinstance(block, (QuadraticMap, DisplacementSensor)) else WALK * 1e-6
    if isinstance(block, Dac):
        u = WALK / 5.0
    block.reset()
    stepped = np.array([block.step(float(x)) for x in u])
    block.reset()
    batched = np.concatenate(
        [block.process(u[:250]), block.process(u[250:251]), block.process(u[251:])]
    )
    scale = np.max(np.abs(stepped))
    assert scale > 0
    assert np.max(np.abs(stepped - batched)) <= 1e-12 * scale
    block.reset()
    assert np.array_equal(block.process(u[:100]), batched[:100])


def test_bouc_wen_update_matches_integration_in_voltage() -> None:
    a, beta, gamma = 0.008743, 0.00637, 0.0144905
    for h0, dv in [(0.0, 60.0), (-0.3, 40.0), (0.35, -80.0), (-0.2, -10.0), (0.1, 0.5)]:
        sigma = math.copysign(1.0, dv)

        def rhs(_v: float, h: np.ndarray, sigma: float = sigma) -> list[float]:
            return [a - beta * sigma * h[0] - gamma * abs(h[0])]  # dh/dV along the path

        sol = solve_ivp(rhs, (0.0, dv), [h0], rtol=1e-11, atol=1e-14)
        assert bouc_wen_update(h0, dv, a, beta, gamma) == pytest.approx(sol.y[0, -1], abs=1e-9)


def test_bouc_wen_is_rate_independent() -> None:
    bw = BoucWenHysteresis(**DEFAULTS["hysteresis"]["bouc_wen"])
    coarse = bw.process(np.array([0.0, 50.0, 10.0, 80.0]))[-1]
    bw.reset()
    fine = bw.process(
        np.concatenate(
            [np.linspace(0, 50, 400), np.linspace(50, 10, 77), np.linspace(10, 80, 1000)]
        )
    )[-1]
    assert fine == pytest.approx(coarse, rel=1e-12)


def test_static_pi_play_operator_and_asymmetric_deadzone() -> None:
    pi = StaticPrandtlIshlinskii([0.0, 1.0], [1.0, 1.0])
    y = pi.process(np.array([0.0, 2.0, 1.5, 0.0]))
    # z1 = max(x - 1, min(x + 1, z1)): 0, 1, 1, 1 -> y = x + z1
    assert y.tolist() == [0.0, 3.0, 2.5, 1.0]
    mpi = StaticPrandtlIshlinskii([0.0], [1.0], 0.0, [0.0, 1.0, -1.0], [1.0, 0.5, 2.0])
    assert mpi.process(np.array([2.0, -2.0])).tolist() == [2.5, -4.0]
    with pytest.raises(ValueError, match="thresholds_v"):
        StaticPrandtlIshlinskii([0.0, -1.0], [1.0, 1.0])


def test_log_creep_fit_reproduces_the_log_law_over_0p05_to_2000s() -> None:
    lam = 0.0419
    a, taus, c = log_creep_kelvin_voigt_fit(lam)
    assert taus[0] == pytest.approx(0.05) and taus[-1] == pytest.approx(5000.0)
    t = np.geomspace(0.05, 2000.0, 500)
    k = a + np.sum(c[:, None] * -np.expm1(-t[None, :] / taus[:, None]), axis=0)
    assert np.max(np.abs(k - (1 + lam * np.log10(t / 0.05)))) < 1e-3
    assert np.all(c >= 0) and 0 < a < 1


def test_creep_block_step_response_is_the_log_law() -> None:
    fs = 10.0
    creep = KelvinVoigtCreep.log_law(0.05, 1 / fs)
    d = creep.process(np.ones(int(1000 * fs))) + 1.0  # drive + creep excess
    t = (np.arange(d.size) + 1) / fs
    sel = t >= 0.5
    assert np.max(np.abs(d[sel] - (1 + 0.05 * np.log10(t[sel] / 0.05)))) < 2e-3


def test_dac_quantises_16_bit_over_10v_and_clips() -> None:
    dac = Dac(16, 10.0)
    lsb = 20.0 / 65536
    assert dac.lsb == lsb
    assert dac.step(1.23456) == pytest.approx(round(1.23456 / lsb) * lsb)
    assert abs(dac.step(0.3) - 0.3) <= lsb / 2
    assert dac.step(12.0) == pytest.approx(10.0 - lsb)
    assert dac.step(-12.0) == -10.0
    assert Dac(0, 10.0).step(0.123456789) == 0.123456789


def test_amplifier_first_order_gain_and_limits() -> None:
    fs, bw = 10000.0, 1000.0
    amp = Amplifier(15.0, 1 / fs, bw, True, -30.0, 150.0)
    y = amp.process(np.full(100, 2.0))
    t = (np.arange(100) + 1) / fs
    assert y == pytest.approx(30.0 * (1 - np.exp(-2 * np.pi * bw * t)), rel=1e-12)
    assert amp.step(20.0) < 150.0 and amp.process(np.full(200, 20.0))[-1] == pytest.approx(150.0)
    assert Amplifier(15.0, 1 / fs).step(20.0) == 300.0  # no saturation, no bandwidth


def test_sensor_noise_resolution_delay() -> None:
    s = DisplacementSensor(resolution_m=3e-8, noise_std_m=0.0, delay_samples=2)
    y = s.process(np.array([1e-6, 2e-6, 3.01e-6, 4e-6]))
    assert y[:2].tolist() == [0.0, 0.0]
    assert y[2] == pytest.approx(1e-6, abs=1.5e-8) and y[3] == pytest.approx(2e-6, abs=1.5e-8)
    assert np.allclose(np.round(y / 3e-8), y / 3e-8)
    noisy = DisplacementSensor(noise_std_m=1e-8, seed=5).process(np.zeros(20000))
    assert np.std(noisy) == pytest.approx(1e-8, rel=0.05)
    again = DisplacementSensor(noise_std_m=1e-8, seed=5).process(np.zeros(20000))
    assert np.array_equal(noisy, again)


def test_mechanics_mode_is_exact_zoh_discretisation() -> None:
    f, zeta, dt = 500.0, 0.05, 1e-3  # Td/2 = 1 sample: coarse on purpose
    mech = ModalMechanics([f], [zeta], [1.0], dt)
    y = mech.process(np.ones(40))
    wn = 2 * np.pi * f
    wd = wn * np.sqrt(1 - zeta**2)
    t = (np.arange(40) + 1) * dt
    exact = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    assert np.max(np.abs(y - exact)) < 1e-12


def test_shape_hold_is_exact_for_a_first_order_driver() -> None:
    """x' = -x/T + s, s following a first-order driver: compare with the joint system."""
    tau, dt, big_t = 2e-4, 1e-3, 5e-4
    phi, bp, bc, _ = shape_hold(np.array([[-1 / big_t]]), np.array([1.0]), dt, tau)
    s0, s1, x0 = 0.3, 1.0, 0.1
    target = s1 + (s1 - s0) * math.exp(-dt / tau) / (1 - math.exp(-dt / tau))
    sol = solve_ivp(
        lambda _t, z: [(target - z[0]) / tau, -z[1] / big_t + z[0]],
        (0, dt),
        [s0, x0],
        rtol=1e-12,
        atol=1e-15,
    )
    assert sol.y[0, -1] == pytest.approx(s1, rel=1e-9)
    assert (phi[0, 0] * x0 + bp[0] * s0 + bc[0] * s1) == pytest.approx(sol.y[1, -1], rel=1e-8)


def test_bad_arguments_name_the_parameter() -> None:
    with pytest.raises(ValueError, match="a_per_v"):
        BoucWenHysteresis(0.0, 0.1, 0.1, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        Amplifier(1.0, 1e-3, -5.0)
    with pytest.raises(ValueError, match="delay_samples"):
        DisplacementSensor(delay_samples=-1)
    with pytest.raises(ValueError, match="lambda_per_decade"):
        log_creep_kelvin_voigt_fit(-0.1)
    with pytest.raises(ValueError, match="natural_frequency_hz"):
        ModalMechanics([0.0], [0.1], [1.0], 1e-3)


def test_stiff_overdamped_mode_of_the_reduced_phs_model_is_exact_at_1khz() -> None:
    """Poles -2.09e4 and -1.16e3 rad/s (thesis eq. 3.9) at 1 kHz: exact, stable."""
    den = [1.0, 22017.0, 2.422e7]
    wn = math.sqrt(den[2])
    zeta = den[1] / (2 * wn)
    mech = ModalMechanics([wn / (2 * math.pi)], [zeta], [1.0], 1e-3)
    y = mech.process(np.ones(30))
    p1, p2 = np.roots(den).real
    t = (np.arange(30) + 1) * 1e-3
    exact = 1 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2)
    assert np.max(np.abs(y - exact)) < 1e-12
    release = mech.process(np.zeros(200))  # decays monotonically, no blow-up
    assert np.all(np.diff(release) <= 0) and abs(release[-1]) < 1e-12
