"""Discrete PI / PID controllers: arithmetic, anti-windup, closed loop vs continuous design."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from piezo_openloop.core.feedback import (
    PIController,
    PIDController,
    SlowingIntegralController,
    simulate_closed_loop,
)
from piezo_openloop.core.phs import THESIS_PHS_PARAMS, reduce_phs_model
from piezo_openloop.core.pi_design import THESIS_DESIGN1_GAINS, pi_closed_loop_tf
from piezo_openloop.params.files import dump_params, load_params


class ZOHPlant:
    """Exact zero-order-hold discretisation of num/den, stepped one sample at a time."""

    def __init__(self, num, den, ts):
        a, b, c, d, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss(num, den), ts)
        self.a, self.b, self.c, self.d = a, b.ravel(), c.ravel(), float(d.ravel()[0])
        self.x = np.zeros(a.shape[0])

    def step(self, u):
        y = float(self.c @ self.x) + self.d * u
        self.x = self.a @ self.x + self.b * u
        return y


def reduced():
    p = THESIS_PHS_PARAMS
    return reduce_phs_model(p["M"], p["k"], p["b"], p["alpha"], p["g"][0], p["g"][1])


def test_pi_arithmetic_backward_euler():
    c = PIController(2.0, 10.0, 0.01, -100.0, 100.0)
    u = [c.step(1.0, 0.5) for _ in range(3)]
    # e = 0.5 every sample; I(k) = (k+1) * 0.01 * 0.5
    assert u == pytest.approx([1.0 + 0.05, 1.0 + 0.10, 1.0 + 0.15], rel=1e-14)
    c.reset()
    assert c.integral == 0.0 and c.step(0.0, 0.0) == 0.0


def test_feedforward_term():
    c = PIController(0.0, 0.0, 1e-3, 0.0, 150.0, feedforward_gain=24579 / 0.046311)
    assert c.step(50e-6, 0.0) == pytest.approx(50e-6 * 24579 / 0.046311)


def test_process_equals_step_and_continues_state():
    rng = np.random.default_rng(1)
    r = rng.normal(size=500) * 1e-5
    y = rng.normal(size=500) * 1e-5
    r[100] = math.nan
    a = PIDController(3e5, 4e8, 2.0, 1e-4, -20.0, 30.0, derivative_filter_tau=3e-4)
    b = PIDController.from_params(a.to_params())
    stepped = np.array([a.step(ri, yi) for ri, yi in zip(r, y, strict=True)])
    batch = np.concatenate([b.process(r[:200], y[:200]), b.process(r[200:], y[200:])])
    np.testing.assert_array_equal(stepped, batch)
    assert a.rejected_count == b.rejected_count == 1
    assert np.all((stepped >= -20.0) & (stepped <= 30.0))


def test_nonfinite_sample_is_rejected_and_output_held():
    c = PIController(1.0, 1.0, 1e-3, -5.0, 5.0)
    u0 = c.step(1.0, 0.0)
    integral = c.integral
    assert c.step(math.inf, 0.0) == u0
    assert c.step(1.0, math.nan) == u0
    assert c.integral == integral and c.rejected_count == 2


def test_anti_windup_limits_integral_and_recovery():
    def run(anti_windup):
        c = PIController(0.5, 200.0, 1e-3, 0.0, 1.0, anti_windup=anti_windup)
        plant = ZOHPlant([1.0], [0.01, 1.0], 1e-3)  # 1 m/V, 10 ms lag
        _, y1 = simulate_closed_loop(c, plant.step, np.full(2000, 2.0))  # 2 m: unreachable
        integral_saturated = c.integral
        u2, y2 = simulate_closed_loop(c, plant.step, np.full(3000, 0.5), y1[-1])
        return c, integral_saturated, u2, y2

    c_aw, i_aw, u_aw, y_aw = run(True)
    _, i_no, u_no, _ = run(False)
    assert np.all((u_aw >= 0.0) & (u_aw <= 1.0))
    assert c_aw.saturated_count > 1000
    # Clamping keeps Ki*I near u_max; without it I grows to ~ 2 s * 1 m.
    assert 200.0 * i_aw < 1.0
    assert i_no > 1.9

    # After the reference drops to 0.5 m, anti-windup leaves saturation at once, the
    # wound-up integrator only after ~ i_no / 0.5 m = 3.8 s.
    def samples_saturated(u):
        return int(np.argmax(u < 1.0)) if np.any(u < 1.0) else u.size

    assert samples_saturated(u_aw) < 5
    assert samples_saturated(u_no) > 2000
    assert abs(y_aw[-1] - 0.5) < 1e-3


def test_design1_loop_matches_continuous_closed_loop():
    num, den = reduced()
    ts = 1e-6
    n = 5000
    plant = ZOHPlant(num, den, ts)
    c = PIController(*THESIS_DESIGN1_GAINS, ts, -150.0, 150.0)
    r = np.full(n, 10e-6)  # 10 um step (needs < 10 V)
    u, y = simulate_closed_loop(c, plant.step, r)
    t = np.arange(1, n + 1) * ts
    _, y_ct = scipy.signal.step(
        scipy.signal.lti(*pi_closed_loop_tf(num, den, *THESIS_DESIGN1_GAINS)), T=t
    )
    assert c.saturated_count == 0
    kp, ki = THESIS_DESIGN1_GAINS
    assert u[0] == pytest.approx((kp + ki * ts) * 10e-6, rel=1e-12)
    assert u[-1] == pytest.approx(10e-6 * 24579 / 0.046311, rel=1e-3)  # static V = k r / alpha
    assert np.max(np.abs(y - 10e-6 * y_ct)) < 0.01 * 10e-6
    assert y.max() < 10e-6 * 1.005  # no overshoot (thesis design goal)


def test_pid_filtered_derivative_on_measurement():
    ts, tau, kd = 1e-3, 5e-3, 2.0
    c = PIDController(0.0, 0.0, kd, ts, -1e3, 1e3, derivative_filter_tau=tau)
    # reference step: no derivative kick
    assert c.step(1.0, 0.0) == 0.0
    assert c.step(1.0, 0.0) == 0.0
    # measurement ramp of slope 3 m/s: derivative term -> -kd * 3
    u = [c.step(1.0, 3.0 * ts * k) for k in range(1, 200)]
    assert u[-1] == pytest.approx(-kd * 3.0, rel=1e-6)
    assert abs(u[0]) < abs(u[-1])  # filtered, not a raw difference


def test_params_round_trip_through_yaml(tmp_path):
    c = PIController(*THESIS_DESIGN1_GAINS, 1e-4, 0.0, 150.0, feedforward_gain=5.3e5)
    dump_params({"pi": c.to_params()}, tmp_path / "pi.yaml")
    c2 = PIController.from_params(load_params(tmp_path / "pi.yaml")["pi"])
    assert c2.to_params() == c.to_params()
    with pytest.raises(ValueError, match="ki"):
        PIController.from_params({"kp": 1.0})


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"kp": -1.0}, "kp"),
        ({"ki": math.nan}, "ki"),
        ({"sample_period": 0.0}, "sample_period"),
        ({"u_min": 5.0, "u_max": 5.0}, "u_max"),
    ],
)
def test_bad_arguments(kwargs, name):
    base = {"kp": 1.0, "ki": 1.0, "sample_period": 1e-3, "u_min": 0.0, "u_max": 1.0}
    base.update(kwargs)
    with pytest.raises(ValueError, match=name):
        PIController(**base)
    with pytest.raises(ValueError, match="derivative_filter_tau"):
        PIDController(1.0, 1.0, 1.0, 1e-3, 0.0, 1.0, derivative_filter_tau=0.0)
    with pytest.raises(ValueError, match="measurement"):
        PIController(1.0, 1.0, 1e-3, 0.0, 1.0).process([1.0, 2.0], [1.0])


def test_slowing_integral_controller_time_constant_grows_with_time():
    ts, k = 1e-2, 2e-6
    ctrl = SlowingIntegralController(ts, k, lag_fraction=0.1, tau_min_s=0.05, u_min=0, u_max=50)
    # against a static plant y = k u the error closes by ts / tau per sample
    _, y = simulate_closed_loop(ctrl, lambda v: k * v, np.full(3000, 20e-6))
    e = 20e-6 - y
    assert y[-1] == pytest.approx(20e-6, rel=1e-9)
    # first samples: tau = tau_min; later tau = 0.1 t, so a disturbance decays slower
    assert e[1] == pytest.approx(e[0] * (1 - ts / 0.05), rel=1e-9)
    ctrl.reset()
    assert ctrl.step(20e-6, 0.0) == pytest.approx((ts / 0.05) * 20e-6 / k)
    assert ctrl.step(float("nan"), 0.0) == ctrl.step(float("nan"), 0.0)
    assert ctrl.rejected_count == 2
    assert SlowingIntegralController(ts, k, u_max=1.0).step(1.0, 0.0) == 1.0  # clipped


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"sample_period": 0.0}, "sample_period"),
        ({"plant_gain_m_per_v": -1.0}, "plant_gain_m_per_v"),
        ({"tau_min_s": float("nan")}, "tau_min_s"),
        ({"lag_fraction": -0.1}, "lag_fraction"),
        ({"u_min": 5.0, "u_max": 5.0}, "u_min"),
    ],
)
def test_slowing_integral_controller_refuses_bad_parameters(kwargs, name):
    args = {"sample_period": 1e-2, "plant_gain_m_per_v": 1e-6, **kwargs}
    with pytest.raises(ValueError, match=name):
        SlowingIntegralController(**args)
