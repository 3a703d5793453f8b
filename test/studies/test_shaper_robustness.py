"""Shaper robustness as residual vibration with the mode detuned (issue 14; a few s).

The bound is derived from the analytic residual-vibration curves V(w) of the two shapers'
discrete taps (the shaper's sensitivity function), not from a run: a measured V belongs
to a shaper's curve when it lies on that curve's side of their geometric mean
sqrt(V_zv(w) V_zvd(w)) (the midpoint on the log scale on which the curves differ by a
factor of about 3 at +-20 %).  Every other plant effect (hysteresis, creep, amplifier,
quantisation, noise) is on, which is why the bound is not the ZVD curve itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.workflows.studies import shaper_robustness as sr


@pytest.fixture(scope="module")
def study():
    return sr.compute(detunings=(-0.2, 0.2))


def _row(rows, shaper, detuning):
    return next(r for r in rows if r["shaper"] == shaper and r["detuning"] == detuning)


@pytest.mark.parametrize("preset", sr.PRESETS)
@pytest.mark.parametrize("detuning", [-0.2, 0.2])
def test_zvd_residual_at_20_percent_is_below_zv_and_on_its_own_analytic_curve(
    study, preset, detuning
):
    rows = study[preset]["rows"]
    zv, zvd = _row(rows, "zv", detuning), _row(rows, "zvd", detuning)
    assert zvd["a_res_um"] < zv["a_res_um"]
    assert zvd["v_pct"] < zv["v_pct"]
    bound = np.sqrt(zv["taps_pct"] * zvd["taps_pct"])
    assert zvd["v_pct"] < bound  # ZVD's robustness, not ZV's
    assert zv["v_pct"] > bound  # and the measurement can tell them apart
    # the analytic curves themselves: ZVD about a third of ZV at +-20 % (undamped:
    # cos^2 against |cos| of pi w / (2 wn), 9.5 % against 31 %)
    assert 5.0 < zvd["taps_pct"] < 12.0 < 25.0 < zv["taps_pct"] < 35.0


def test_residual_amplitude_recovers_a_damped_sine_on_a_drift():
    wn, zeta = 2 * np.pi * 500.0, 0.02
    t = np.arange(0.0, 0.03, 1e-4)
    tw = 0.005
    tau = t - tw
    wd = wn * np.sqrt(1 - zeta**2)
    y = 30e-6 + 1e-4 * tau + 2e-6 * np.exp(-zeta * wn * tau) * np.cos(wd * tau + 0.7)
    noise = np.random.default_rng(0).normal(0.0, 1e-8, t.size)
    amp, se = sr.residual_amplitude(t, y + noise, tw, wn, zeta)
    assert amp == pytest.approx(2e-6, rel=0.01)
    assert 0 < se < 0.01 * amp
    with pytest.raises(ValueError, match="window"):
        sr.residual_amplitude(t[:5], y[:5], tw, wn, zeta)


def test_render_has_one_table_per_preset(study):
    text = "\n".join(sr.render(study))
    assert text.count("| shaper | mode detuning |") == len(sr.PRESETS)
    assert "| ZVD | +20 % |" in text and "| ZV | -20 % |" in text
