"""The identification-range study behind the bimorph hysteresis miss (docs/results.md)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.studies.hysteresis_range import hysteresis_range_study, render, voltage_triangle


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


def test_covering_the_negative_voltages_trades_the_falling_for_the_rising_branch(study):
    paper, extended = study["paper"]["branches"], study["extended"]["branches"]
    # the 0..peak triangles alone: the falling branch misses +-1 % at every amplitude
    assert all(_worst(paper[run]["falling"]) > 2.0 for run in paper)
    # records down to -15 V pull the falling branches in ...
    assert all(_worst(extended[r]["falling"]) < _worst(paper[r]["falling"]) for r in paper)
    # ... and push the 30 V rising branch from rest out, so +-1 % is still missed
    assert _worst(extended["30 V"]["rising"]) > 2 * _worst(paper["30 V"]["rising"])
    assert _worst(extended["30 V"]["rising"]) > 1.0


def test_render_has_one_row_per_fit_and_run(study):
    lines = render(study)
    assert len(lines) == 2 + 2 * 3
    assert lines[-1].startswith("| those + 0 -> peak -> -15 V -> 0 | ")
