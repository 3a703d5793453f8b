"""The identification-range study behind the bimorph hysteresis miss (docs/results.md)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.workflows.studies.hysteresis_range import (
    hysteresis_range_study,
    render,
    voltage_triangle,
)


def test_voltage_triangle_goes_to_the_negative_voltage_and_back_to_zero():
    v = voltage_triangle(30.0, 6.0, fs=100.0)
    assert v[0] == 0.0 and np.max(v) == pytest.approx(30.0)
    assert np.min(v) == pytest.approx(-6.0)
    assert abs(v[-1]) <= 30.0 / 5.0 / 100.0 + 1e-12
    assert np.array_equal(voltage_triangle(30.0, fs=100.0)[:500], v[:500])  # same rise


@pytest.fixture(scope="module")
def study():
    return hysteresis_range_study()


def _worst(rng):
    return max(abs(rng[0]), abs(rng[1]))


def test_both_the_model_type_and_the_negative_records_are_needed(study):
    within = {
        (kind, name): all(
            _worst(br[side]) <= 1.0
            for br in study[kind][name]["branches"].values()
            for side in ("rising", "falling")
        )
        for kind in ("modified_pi", "shaped_pi")
        for name in ("paper", "extended")
    }
    # only the shaped PI identified over the negative voltages meets +-1 % everywhere
    assert within == {
        ("modified_pi", "paper"): False,
        ("modified_pi", "extended"): False,
        ("shaped_pi", "paper"): False,
        ("shaped_pi", "extended"): True,
    }
    mod, shp = study["modified_pi"], study["shaped_pi"]
    # without records below 0 V both miss at the bottom of the falling branch
    for kind in (mod, shp):
        assert max(_worst(br["falling"]) for br in kind["paper"]["branches"].values()) > 1.5
    # with them, the modified PI trades the falling branch for the rising one from rest
    assert _worst(mod["extended"]["branches"]["30 V"]["rising"]) > 2.0


def test_render_has_one_row_per_model_fit_and_run(study):
    lines = render(study)
    assert len(lines) == 2 + 2 * 2 * 3
    assert lines[-1].startswith("| shaped_pi | those + 0 -> peak -> -15 V -> 0 | ")
