"""The thesis's actuator models (docs/models.md s.5): reduced PHS model, linearised matrices,
and the discretised plant against the ODEs integrated directly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from piezo_openloop.core.phs import (
    THESIS_PHS_PARAMS,
    PhsParameters,
    linearised_phs_state_space,
    reduced_phs_transfer_function,
)
from piezo_openloop.plant import (
    Plant,
    PortHamiltonianActuator,
    load_plant,
    modal_parameters_from_mass_spring_damper,
)
from piezo_openloop.plant.config import DEFAULTS

PHS = DEFAULTS["hysteresis"]["phs"]  # thesis Table 2.1
BW = DEFAULTS["hysteresis"]["bouc_wen"]  # thesis Table 2.2


def test_reduced_phs_transfer_function_eq_3_9() -> None:
    num, den = reduced_phs_transfer_function(PHS)
    assert num == pytest.approx([45.64], rel=1e-3)
    assert den == pytest.approx([1.0, 22017.0, 2.422e7], rel=1e-3)
    poles = np.sort(np.roots(den).real)
    assert poles[0] == pytest.approx(-2.09e4, rel=5e-3)
    assert poles[1] == pytest.approx(-1.16e3, rel=5e-3)


def test_linearised_state_space_eq_3_29_and_global_stability_numbers() -> None:
    a, b = linearised_phs_state_space(PHS)
    assert a.shape == (4, 4) and b.shape == (4, 1)
    assert a[0, 0] == pytest.approx(-0.6002 / 5.6425e-7)
    assert a[2, 3] == pytest.approx(1 / 1.0148e-3)
    assert a[3, 2] == -24579.0
    assert b.ravel().tolist() == [0.0, 0.0, 0.0, 0.046311]
    # the thesis's test (eqs. 3.29-3.31) with Kp, Ki of eq. 3.14 reproduces 0.022653
    kp, ki = 8.5811e5, 9.6755e8
    k1 = np.array([[0.0, 0.0, kp, 0.0]])
    mq = np.array([[0.0, 0.0, 1.0, 0.0]])
    acl = np.block([[a - b @ k1, -b * ki], [mq, np.zeros((1, 1))]])
    p = solve_continuous_lyapunov(acl.T, -np.eye(5))
    eig = np.sort(np.linalg.eigvals(p @ np.diag([1.0, 1, 0, 0, 0])).real)
    assert eig[-1] == pytest.approx(0.022653, rel=1e-4)
    assert eig[-2] == pytest.approx(1.4585e-6, rel=1e-3)


def test_the_plant_default_is_the_thesis_table_in_plant_names() -> None:
    assert PhsParameters.from_params(PHS) == PhsParameters.from_params(THESIS_PHS_PARAMS)
    for x, y in zip(
        linearised_phs_state_space(PHS), linearised_phs_state_space(THESIS_PHS_PARAMS), strict=True
    ):
        assert np.array_equal(x, y)


def test_phs_functions_accept_a_full_params_tree() -> None:
    tree = {"plant": {"hysteresis": {"phs": PHS}}}
    assert reduced_phs_transfer_function(tree)[1] == pytest.approx(
        reduced_phs_transfer_function(PhsParameters.from_params(PHS))[1]
    )
    with pytest.raises(ValueError, match="mass_kg"):
        PhsParameters.from_params({"stiffness_n_per_m": 1.0})


def _phs_rhs(p: PhsParameters, v_of_t):  # thesis eq. (2.5) with dead zones (2.6)
    n = len(p.capacitance_f)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        dx = np.empty_like(x)
        vel = x[n + 1] / p.mass_kg
        force = p.transducer_ratio_c_per_m * v_of_t(t) - p.stiffness_n_per_m * x[n]
        force -= p.damping_n_s_per_m * vel
        for i in range(n):
            vi = x[i] / p.capacitance_f[i]
            half = p.deadzone_width_v[i] / 2
            dz = vi + half if vi < -half else (vi - half if vi > half else 0.0)
            dx[i] = -p.conductance_s[i] * dz + p.transducer_ratio_c_per_m * vel
            force -= p.transducer_ratio_c_per_m * vi
        dx[n] = vel
        dx[n + 1] = force
        return dx

    return rhs


def test_phs_discretisation_matches_direct_integration_at_1khz() -> None:
    """Stiff hysteron (g1/C1 ~ 1e6 1/s) at 1 kHz: exact per region, refined on switches."""
    fs, n = 1000.0, 60
    t_k = np.arange(n) / fs
    u = 60.0 * np.sin(2 * np.pi * 25.0 * t_k) + 20.0 * (t_k > 0.03)
    p = PhsParameters.from_params(PHS)
    block = PortHamiltonianActuator(p, 1 / fs, 0.0, refine_levels=4)
    y = block.process(u)
    x = np.zeros(4)
    ref = np.empty(n)
    for k in range(n):  # ZOH: the value of interval k applies on [t_k, t_k + Ts]
        sol = solve_ivp(
            lambda t, s, k=k: _phs_rhs(p, lambda _t: u[k])(t, s),
            (t_k[k], t_k[k] + 1 / fs),
            x,
            method="Radau",
            rtol=1e-8,
            atol=[1e-14, 1e-14, 1e-12, 1e-12],
        )
        x = sol.y[:, -1]
        ref[k] = x[2]
    assert np.all(np.isfinite(y))
    assert np.max(np.abs(y - ref)) < 5e-4 * np.max(np.abs(ref))


def test_phs_is_stable_and_settles_to_the_static_equilibrium_at_1khz() -> None:
    p = PhsParameters.from_params(PHS)
    block = PortHamiltonianActuator(p, 1e-3, 0.0, refine_levels=0)
    y = block.process(np.full(2000, 50.0))
    q1, q2, q, mom = block.x
    assert np.all(np.isfinite(y)) and abs(mom) < 1e-12
    # eq. (2.9): q* = alpha / k (V - sum Q_i / C_i), hysterons at rest in the dead zone
    v_h = q1 / p.capacitance_f[0] + q2 / p.capacitance_f[1]
    assert q == pytest.approx(p.transducer_ratio_c_per_m / p.stiffness_n_per_m * (50.0 - v_h))
    assert abs(q1 / p.capacitance_f[0]) <= p.deadzone_width_v[0] / 2 + 1e-6
    assert abs(q2 / p.capacitance_f[1]) <= p.deadzone_width_v[1] / 2 + 1e-6


def test_bouc_wen_with_mass_spring_damper_matches_eq_2_2() -> None:
    """The plant's static Bouc-Wen + modal mechanics is the thesis's eq. (2.2)."""
    mass, damping = 9.4023e-4, 5.2
    f, zeta = modal_parameters_from_mass_spring_damper(mass, BW["stiffness_n_per_m"], damping)
    fs, bw_hz = 10000.0, 1000.0
    params = {
        "sample_rate_hz": fs,
        "plant": {
            "electronics": {"amplifier_gain": 15.0, "bandwidth_hz": bw_hz},
            "hysteresis": {"model": "bouc_wen"},
            "mechanics": {
                "enabled": True,
                "natural_frequency_hz": [f],
                "damping_ratio": [zeta],
                "modal_gain": [1.0],
            },
        },
    }
    plant = Plant.from_params(params, seed=0)
    n = 400
    cmd = 75.0 * np.sin(2 * np.pi * 50.0 * np.arange(n) / fs) + 45.0
    y = plant.process(cmd)
    tau = 1 / (2 * np.pi * bw_hz)
    k, kv, kh = BW["stiffness_n_per_m"], BW["kv_n_per_v"], BW["kh_n"]
    a, beta, gamma = BW["a_per_v"], BW["beta_per_v"], BW["gamma_per_v"]

    def rhs(t: float, s: np.ndarray) -> list[float]:
        v, h, yy, p = s
        dv = (cmd[min(int(t * fs), n - 1)] - v) / tau
        dh = a * dv - beta * abs(dv) * h - gamma * dv * abs(h)
        return [dv, dh, p / mass, -k * yy - damping * p / mass + kv * v - kh * h]

    t_end = (np.arange(n) + 1) / fs
    sol = solve_ivp(
        rhs,
        (0, t_end[-1]),
        [0, 0, 0, 0],
        t_eval=t_end,
        method="DOP853",
        rtol=1e-10,
        atol=1e-13,
        max_step=1 / fs / 4,
    )
    ref = sol.y[2]
    assert np.max(np.abs(y - ref)) < 1.5e-3 * np.max(np.abs(ref))


def test_phs_plant_preset_runs_at_1khz_and_10khz_consistently() -> None:
    """The same continuous plant sampled at two rates agrees at common instants."""
    out = {}
    for fs in (1000.0, 10000.0):
        params = load_plant("thesis_phs", seed=0, sample_rate_hz=fs).to_params()
        params["plant"]["sensor"]["enabled"] = False
        params["plant"]["electronics"]["dac_bits"] = 0
        plant = Plant.from_params(params, seed=0)
        m = int(0.2 * fs)
        t = np.arange(m) / fs
        cmd = np.where(t < 0.1, 60.0, 20.0)  # steps on the common grid
        out[fs] = plant.process(cmd)
    coarse = out[1000.0]
    fine = out[10000.0][9::10]
    assert np.max(np.abs(coarse - fine)) < 1e-3 * np.max(np.abs(fine))


def test_siso_ss2tf_is_scipy_ss2tf_to_the_last_bit():
    """The plant's modes are converted without scipy.signal (plant/mechanics.py); the
    coefficients are those of scipy.signal.ss2tf, bit for bit, over a spread of modes."""
    from scipy.signal import ss2tf

    from piezo_openloop.plant.discretise import shape_hold
    from piezo_openloop.plant.mechanics import siso_ss2tf

    rng = np.random.default_rng(7)
    for _ in range(200):
        wn = 2 * np.pi * 10 ** rng.uniform(1, 4)
        zeta, gain = rng.uniform(0.0, 0.9), rng.uniform(0.1, 2.0)
        dt, tau = 10 ** rng.uniform(-5, -2), rng.choice([0.0, 10 ** rng.uniform(-6, -3)])
        a_c = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        phi, b_prev, b_cur, _ = shape_hold(a_c, np.array([0.0, gain * wn * wn]), dt, tau)
        b = (phi @ b_cur + b_prev).reshape(2, 1)
        c = np.array([[1.0, 0.0]])
        num, den = ss2tf(phi, b, c, np.array([[b_cur[0]]]))
        num2, den2 = siso_ss2tf(phi, b, c, float(b_cur[0]))
        assert np.array_equal(num2, num[0]) and np.array_equal(den2, den)
