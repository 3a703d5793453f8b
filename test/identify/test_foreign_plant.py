"""identify -> feedforward on an actuator the project was not built on
(:mod:`foreign_plant`): the hysteresis is identified (held-out selection, CLI default)
from a triangle train of mixed amplitudes, and the compensated drive of a *different*
triangle (other amplitude and frequency, not used for fitting) beats the linear
baseline V = y_r / k on the same plant.

Scored as the report scores a triangle: the worst |y - y_r| in % of the stroke, after
the first period, with only the actuator's known constant sensor offset
(``foreign_plant.OFFSET_M``) removed (no mean error removed: a gain or offset the model
gets wrong counts).  The +-1 % target of the simulated presets is not met on this
foreign actuator (1.38 % measured, baseline 48 %; 6.6 % before the sequential path took
the joint path's reference frame); the bars checked are the
ones README states: at most FOREIGN_BAR_PCT, and below a quarter of the baseline's.
``pytest -s`` prints the figures."""

from __future__ import annotations

import numpy as np
import pytest
from foreign_plant import OFFSET_M, foreign_displacement

from piezo_openloop.core.hysteresis import hysteresis_from_params
from piezo_openloop.identify import identify_model
from piezo_openloop.io.run_data import RunData

FS = 100.0
#: the worst error (% of stroke) the test allows on this foreign actuator (README)
FOREIGN_BAR_PCT = 10.0


def _triangle(t: np.ndarray, period: float, lo: float, hi: float) -> np.ndarray:
    phase = (t / period) % 1.0
    return lo + (hi - lo) * (1 - np.abs(2 * phase - 1))


def _run(t, v, y) -> RunData:
    return RunData(time=t, sample_rate_hz=FS, drive_voltage=v, displacement=y)


@pytest.fixture(scope="module")
def model():
    t = np.arange(0, 60.0, 1 / FS)
    amp = np.repeat([100.0, 60.0, 100.0, 30.0, 80.0, 100.0], 10 * int(FS))
    v = _triangle(t, 5.0, 0.0, 1.0) * amp[: t.size]
    y = foreign_displacement(v, FS)
    return identify_model(
        [("hysteresis", _run(t, v, y))], ["hysteresis"], {"hysteresis_model": "auto"}
    )


def test_identified_model_compensates_an_unseen_triangle(model):
    h = model.params["hysteresis"]
    t = np.arange(0, 24.0, 1 / FS)
    ref = _triangle(t, 8.0, 10e-6, 70e-6)  # other amplitude and period than the record
    inverse = hysteresis_from_params(h).inverse()
    inverse.reset()
    v_comp = inverse.process(ref)
    k = model.params["static_gain_m_per_v"]
    err_comp = foreign_displacement(v_comp, FS) - ref
    err_base = foreign_displacement(ref / k, FS) - ref
    tail = t >= 8.0  # after the first period
    stroke = float(np.ptp(ref))
    worst_comp = 100 * np.max(np.abs(err_comp[tail] - OFFSET_M)) / stroke
    worst_base = 100 * np.max(np.abs(err_base[tail] - OFFSET_M)) / stroke
    print(f"foreign actuator, unseen triangle: worst {worst_comp:.2f} % of stroke "
          f"(baseline {worst_base:.2f} %)")  # fmt: skip
    assert worst_comp <= FOREIGN_BAR_PCT, (worst_comp, worst_base)
    assert worst_comp < 0.25 * worst_base, (worst_comp, worst_base)
    assert model.details["hysteresis"]["held_out"]  # chosen on held-out data
