"""The null gates of ``diagnose`` with reference records (issue 17): a catch-all refit is
not named on a residual that is within the model's own error on the references, and
saturation needs a flat output on the approach to the limit, not only after it."""

from __future__ import annotations

import numpy as np

from piezo_openloop.diagnose.evidence import saturation_signature
from piezo_openloop.diagnose.workflow import Candidate, _allow, _approach_flatness


def _sine(n=2000):
    t = np.linspace(0.0, 2.0, n)
    return 50.0 + 40.0 * np.sin(2 * np.pi * t - np.pi / 2)  # two peaks at 90 V


def test_a_clipped_drive_is_flat_on_the_approach_too():
    v = _sine()
    y_hat = 1e-6 * v  # the model: the output follows the drive
    y = 1e-6 * np.minimum(v, 80.0)  # the actuator: clipped at 80 V
    params = {"v_min": float(v.min()), "v_max": 80.0, "_range": [float(v.min()), 90.0]}
    ev = _approach_flatness(v, y - y_hat, y_hat, params)
    assert ev["present"] and ev["approach_ratio"] < 0.05


def test_an_output_flat_only_after_the_peak_is_not_a_clip():
    """A hysteresis of another family: the branch after a reversal starts flat (the
    small reversible slope), while before the peak the output still rises with the
    model.  With a drive that rises fast and falls slowly, the whole-run test calls
    that flat; the approach-side test does not."""
    ramp = np.concatenate([np.linspace(10.0, 90.0, 50), np.linspace(90.0, 10.0, 1800)])
    v = np.tile(ramp, 2)
    y_hat = 1e-6 * v
    y = y_hat.copy()
    beyond = v >= 80.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], beyond.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        peak = a + int(np.argmax(v[a:b]))
        y[peak:b] = y[peak]  # flat after the reversal only
    params = {"v_min": 10.0, "v_max": 80.0, "_range": [10.0, 90.0]}
    assert saturation_signature(v, y - y_hat, y_hat, params)["present"]
    approach = _approach_flatness(v, y - y_hat, y_hat, params)
    assert not approach["present"] and approach["approach_ratio"] > 0.9


def _catch_all(before_rms: float, after_rms: float) -> Candidate:
    c = Candidate("static_gain", {"gain": 1.01})
    c.holdout_rms_before, c.holdout_rms = before_rms, after_rms
    c.earns_place = True
    return c


def test_a_catch_all_within_the_model_error_is_not_named():
    stroke = 100e-6
    allowance = {"holdout_rms_fraction": 0.03, "removed_fraction": {"static_gain": 0.001}}
    # removes far more than on the references, but the residual it works on (2 % of
    # stroke) is no larger than what the model leaves on them (3 %): not named
    c = _catch_all(2e-6, 1e-6)
    _allow(c, allowance, stroke)
    assert not c.earns_place and c.within_model_error
    assert c.evidence["residual_fraction_of_stroke"] < c.evidence["model_error_fraction_of_stroke"]
    # a residual beyond the model's own error, of which it removes enough: named
    c = _catch_all(5e-6, 1e-6)
    _allow(c, allowance, stroke)
    assert c.earns_place and c.evidence["present"]
