"""Reference trajectories: exact sample times and the published experiment shapes."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.reference import reference_signal, sample_count, sample_times


def test_stamps_are_exact_multiples_of_the_period():
    t = sample_times(5, 1000.0, t_start=2.0)
    assert t.tolist() == [2.0, 2.001, 2.002, 2.003, 2.004]


def test_triangle_is_the_bimorph_papers_unipolar_wave():
    sc = {
        "type": "triangle",
        "amplitude_m": 90.0,
        "frequency_hz": 0.1,
        "start_time_s": 0.0,
        "duration_s": 20.0,
    }
    t = sample_times(sample_count(sc, 1000.0), 1000.0)
    y = reference_signal(sc, t)
    assert y[0] == 0.0 and y.max() == pytest.approx(90.0) and y[5000] == pytest.approx(90.0)
    assert y[10000] == pytest.approx(0.0)


def test_step_staircase_sine_chirp():
    t = sample_times(3000, 1000.0)
    step = reference_signal({"type": "step", "amplitude_m": 1.0, "start_time_s": 0.1}, t)
    assert step[99] == 0.0 and step[100] == 1.0
    stair = reference_signal(
        {"type": "staircase", "levels_m": [1.0, 2.0], "dwell_s": 1.0, "start_time_s": 0.0}, t
    )
    assert stair[999] == 1.0 and stair[1000] == 2.0 and stair[2999] == 2.0
    sine = reference_signal(
        {"type": "sine", "amplitude_m": 2.0, "frequency_hz": 1.0, "start_time_s": 0.0}, t
    )
    assert sine[0] == 0.0 and sine[500] == pytest.approx(2.0)
    chirp = reference_signal(
        {"type": "chirp", "amplitude_m": 1.0, "start_time_s": 0.0, "duration_s": 3.0}, t
    )
    assert np.all((chirp >= 0.0) & (chirp <= 1.0))


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("type", "square", "scenario.type"),
        ("duration_s", 0.0, "scenario.duration_s"),
        ("bogus", 1.0, "unknown field"),
    ],
)
def test_bad_scenarios_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        reference_signal({field: value}, np.zeros(3))


def test_piecewise_linear_interpolates_and_holds_the_last_level():
    sc = {
        "type": "piecewise_linear",
        "times_s": [0.0, 5.0, 10.0, 12.5],
        "levels_m": [0.0, 40.0, -20.0, 0.0],
        "start_time_s": 1.0,
        "offset_m": 3.0,
        "duration_s": 20.0,
    }
    y = reference_signal(sc, np.array([0.5, 1.0, 3.5, 6.0, 8.5, 11.0, 12.25, 15.0]))
    np.testing.assert_allclose(y, [3.0, 0.0, 20.0, 40.0, 10.0, -20.0, -10.0, 0.0])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"times_s": [0.0, 1.0]}, "one time per level"),
        ({"times_s": [0.0, 2.0, 1.0]}, "strictly increasing"),
        ({"times_s": [-1.0, 1.0, 2.0]}, ">= 0"),
    ],
)
def test_piecewise_linear_refuses_bad_times(change, message):
    sc = {"type": "piecewise_linear", "levels_m": [0.0, 1.0, 0.0], **change}
    with pytest.raises(ValueError, match=message):
        reference_signal(sc, np.zeros(3))
