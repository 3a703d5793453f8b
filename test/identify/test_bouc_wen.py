"""Bouc-Wen (Duhem-class) hysteresis: the streaming contract, the exact inverse, the fit,
and held-out selection choosing it only when the data needs it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.core.hysteresis.bouc_wen import BoucWenHysteresis
from piezo_openloop.core.hysteresis.compensator import hysteresis_from_params, scale_hysteresis
from piezo_openloop.identify.bouc_wen_fit import fit_bouc_wen_records
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.selection import select_hysteresis
from piezo_openloop.identify.workflow import _virgin_curve


def _ramps(points, per_volt=4):
    out = [np.array([points[0]], float)]
    for a, b in itertools.pairwise(points):
        n = max(1, int(abs(b - a) * per_volt))
        out.append(a + (b - a) * np.arange(1, n + 1) / n)
    return np.concatenate(out)


def _duhem(v, alpha=0.03, c=1.0e-6, b=0.45e-6):
    """Coleman-Hodgdon hysteresis, per sample (not the model's equations): m."""
    y, last, out = 0.0, float(v[0]), np.empty(v.size)
    for k, vk in enumerate(v):
        dv = vk - last
        y += alpha * abs(dv) * (c * vk - y) + b * dv
        out[k], last = y, vk
    return out


MODEL = BoucWenHysteresis(0.012, 0.006, [1e-7, 1.4e-6, -6e-7, 2e-10, -2e-10, 5e-11])


def test_step_and_process_agree_and_reset_returns_to_rest():
    x = np.concatenate([_ramps([0, 60, 10, 45, -10, 30]), [90.0, 5.0, 40.0]])  # jumps
    MODEL.reset()
    y_proc = MODEL.process(x)
    MODEL.reset()
    y_step = np.array([MODEL.step(v) for v in x])
    np.testing.assert_allclose(y_proc, y_step, rtol=1e-12, atol=1e-18)
    MODEL.reset()
    assert MODEL.state == (0.0, 0.0)


def test_loops_do_not_close_the_way_a_pi_loop_does():
    # from rest, the same triangle twice: the second peak differs (no return-point memory)
    x = _ramps([0, 80, 0, 80, 0])
    MODEL.reset()
    y = MODEL.process(x)
    half = x.size // 2
    assert abs(y[:half].max() - y[half:].max()) > 1e-7


def test_inverse_reproduces_the_targets_through_the_forward_model():
    comp = HysteresisCompensator.from_params(MODEL.to_params())
    t = np.linspace(0, 1, 3000)
    y_d = 5e-6 + 50e-6 * np.abs(np.sin(2 * np.pi * 1.5 * t)) ** 1.5
    v = comp.process(y_d)
    fwd = hysteresis_from_params(MODEL.to_params())
    np.testing.assert_allclose(fwd.process(v), y_d, atol=1e-12)
    comp.reset()
    assert comp.step(float(y_d[0])) == pytest.approx(v[0])


def test_inverse_of_jumps_and_of_targets_out_of_reach():
    """Jumps larger than one substep take the bracketed root search: still exact through
    the forward model; a target beyond the range gives the range end, as the model's
    closest reachable output."""
    comp = HysteresisCompensator.from_params(MODEL.to_params())
    y_d = np.repeat([0.0, 30e-6, 10e-6, 80e-6, 5e-6, 60e-6], 50)
    v = comp.process(y_d)
    assert np.max(np.abs(np.diff(v))) > 10 * MODEL.max_step_v  # the search path ran
    fwd = hysteresis_from_params(MODEL.to_params())
    np.testing.assert_allclose(fwd.process(v), y_d, atol=1e-12)
    comp.reset()
    np.testing.assert_array_equal([comp.step(float(y)) for y in y_d], v)
    comp.reset()
    lo, hi = MODEL.x_range
    assert comp.step(1.0) == hi  # 1 m: far beyond the stroke
    assert comp.step(-1.0) == lo


def test_scaling_scales_the_output():
    doubled = hysteresis_from_params(scale_hysteresis(MODEL.to_params(), 2.0))
    x = _ramps([0, 50, 20])
    MODEL.reset()
    np.testing.assert_allclose(doubled.process(x), 2 * MODEL.process(x), rtol=1e-12)


def test_coefficients_are_read_only_and_the_caller_keeps_its_array():
    """The per-sample code reads a copy of the coefficients made at construction: they
    cannot be changed behind it."""
    coefficients = [1e-7, 1.4e-6, -6e-7, 0.0, 0.0, 0.0]
    given = np.array(coefficients)
    model = BoucWenHysteresis(0.012, 0.006, given)
    with pytest.raises(ValueError, match="read-only"):
        model.c[1] = 0.0
    given[1] = 0.0  # the caller's array is not the model's
    same = BoucWenHysteresis(0.012, 0.006, coefficients)
    assert model.c[1] == 1.4e-6 and model.step(10.0) == same.step(10.0) > 1e-6


def test_fit_on_a_foreign_duhem_record_predicts_an_unseen_trajectory():
    x_fit = _ramps([0, 40, -10, 80, 10, 60, 30, 100, -10, 0])
    model, fit = fit_bouc_wen_records([(x_fit, _duhem(x_fit))])
    assert fit > 99.9
    x_new = _ramps([0, 70, 25, 55, 5, 90, 40])  # other reversal levels
    y_new = _duhem(x_new)
    model.reset()
    err = model.process(x_new) - y_new
    assert np.max(np.abs(err)) < 0.01 * np.ptp(y_new)


def _select(x, y):
    records = [(x, y)]
    opts = IdentifyOptions(hysteresis_model="auto", max_operators=8)
    return select_hysteresis(records, opts, _virgin_curve(records), None)[0]


def test_held_out_selection_takes_bouc_wen_for_a_duhem_record_only():
    x = _ramps([0, 90, 0, 30, 10, 60, 20, 80, 40, 100, 0, 50, 0], per_volt=2)
    assert _select(x, _duhem(x)).model == "bouc_wen"
    pi = PrandtlIshlinskii([0.0, 8.0, 20.0, 35.0], [1.0e-6, 0.3e-6, 0.25e-6, 0.2e-6])
    assert _select(x, pi.process(x)).model != "bouc_wen"
