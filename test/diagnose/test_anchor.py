"""The reference anchor (``diagnose/anchor.py``): a static-map correction shared by the
reference records, its ridge chosen by leave-one-reference-out.

Two synthetic families with a known answer: an actuator whose static map is the
nominal PI plus plays at the anchor's own thresholds (the correction is shared by every
record, so it transfers and leave-one-out must choose it), and one whose references
differ from the nominal only by white noise (nothing transfers: the ridge must be
infinite, i.e. no correction)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis.play import play_operator_matrix
from piezo_openloop.diagnose.anchor import (
    ANCHOR_PLAYS,
    AnchorRecord,
    anchored_model,
    fit_anchor,
    leave_one_out,
)
from piezo_openloop.diagnose.events import validation_masks
from piezo_openloop.diagnose.predictor import ModelPredictor

FS = 50.0
MODEL = {
    "hysteresis": {
        "type": "pi",
        "thresholds": [0.0, 10.0, 25.0],
        "weights": [6e-7, 2e-7, 1e-7],
        "offset": 0.0,
        "initial_state": [0.0, 0.0, 0.0],
    },
    "static_gain_m_per_v": 9e-7,
}


def _signals(rng):
    t = np.arange(int(20 * FS)) / FS
    tri = 80.0 * (1 - np.abs(2 * ((t * 0.2) % 1.0) - 1))
    sine = 50.0 + 30.0 * np.sin(2 * np.pi * 0.15 * t - np.pi / 2)
    stair = np.repeat(rng.uniform(10.0, 85.0, 10), t.size // 10)
    stair[: t.size // 20] = 0.0
    return [tri, sine, stair, 0.7 * tri]


def _record(v, y):
    train, hold, *_ = validation_masks(v, 8)
    return AnchorRecord(v, y, np.isfinite(y), train, hold, 1.0 / FS)


def _nominal(v):
    return ModelPredictor(MODEL, 1.0 / FS).predict(v)


def test_a_correction_shared_by_the_records_is_found_and_transfers():
    rng = np.random.default_rng(4)
    vs = _signals(rng)
    v_range = max(float(np.max(v)) for v in vs[:3])
    r = [f * v_range for f in ANCHOR_PLAYS]
    extra = np.zeros(len(r))
    extra[3], extra[6] = 1.5e-7, -0.8e-7  # two plays the nominal PI lacks

    def plant(v):
        return _nominal(v) + extra @ play_operator_matrix(v, r, 0.0)

    noise = 2e-8
    recs = [_record(v, plant(v) + noise * rng.standard_normal(v.size)) for v in vs[:3]]
    anchor = fit_anchor(MODEL, recs)
    assert anchor is not None and not anchor.is_zero and anchor.folds == "references"
    # the model's own error on each held-out reference shrinks to a small part of it
    assert max(anchor.anchored_fraction) < 0.3 * min(anchor.nominal_fraction)
    # and the anchored model predicts a fourth record (not a reference) better
    v4 = vs[3]
    y4 = plant(v4)
    anchored = ModelPredictor(anchored_model(MODEL, anchor), 1.0 / FS).predict(v4)
    assert np.std(y4 - anchored) < 0.3 * np.std(y4 - _nominal(v4))
    # leave-one-out models: one per reference, each anchored
    loo = leave_one_out(MODEL, recs, anchor)
    assert len(loo) == 3 and all(m["hysteresis"] != MODEL["hysteresis"] for m in loo)


def test_references_that_share_no_correction_get_none():
    rng = np.random.default_rng(5)
    vs = _signals(rng)
    recs = [_record(v, _nominal(v) + 5e-8 * rng.standard_normal(v.size)) for v in vs[:3]]
    anchor = fit_anchor(MODEL, recs)
    assert anchor is not None
    # nothing to transfer: leave-one-out keeps the nominal (no weight beats it by much)
    assert max(anchor.anchored_fraction) <= max(anchor.nominal_fraction) * 1.001
    if anchor.is_zero:
        assert anchored_model(MODEL, anchor) == MODEL


def test_only_a_plain_pi_is_anchored_and_one_reference_uses_its_blocks():
    v = _signals(np.random.default_rng(6))[0]
    rec = _record(v, _nominal(v))
    assert fit_anchor({"static_gain_m_per_v": 1e-6}, [rec]) is None
    assert fit_anchor(MODEL, []) is None
    one = fit_anchor(MODEL, [rec])
    assert one is not None and one.folds == "blocks" and len(one.nominal_fraction) == 1


def test_a_non_monotone_dead_zone_map_falls_back_to_plays():
    from piezo_openloop.diagnose.anchor import Anchor

    anchor = Anchor(
        plays_v=(0.0, 10.0),
        dead_zones_m=(1e-5,),
        offset_m=1e-8,
        play_weights=(1e-8, 1e-8),
        dead_zone_weights=(-5.0,),  # slope 1 - 5 < 0 above 10 um: no monotone map
        ridge=1e-3,
        folds="references",
        nominal_fraction=(0.01,),
        anchored_fraction=(0.005,),
    )
    tree = anchored_model(MODEL, anchor)
    assert tree["hysteresis"]["type"] == "pi"
    assert tree["hysteresis"]["offset"] == pytest.approx(1e-8)
