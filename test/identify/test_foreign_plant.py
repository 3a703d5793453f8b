"""identify -> feedforward on an actuator the project was not built on
(:mod:`foreign_plant`): the hysteresis is identified (held-out selection, CLI default)
from a triangle train of mixed amplitudes, and the compensated drive of a *different*
triangle (other amplitude and frequency, not used for fitting) beats the linear
baseline V = y_r / k on the same plant."""

from __future__ import annotations

import numpy as np
import pytest
from foreign_plant import foreign_displacement

from piezo_openloop.core.hysteresis import hysteresis_from_params
from piezo_openloop.identify import identify_model
from piezo_openloop.io.run_data import RunData

FS = 100.0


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
    offset = np.mean(err_comp[tail])  # the sensor offset is not the compensator's job
    worst_comp = np.max(np.abs(err_comp[tail] - offset))
    worst_base = np.max(np.abs(err_base[tail] - np.mean(err_base[tail])))
    assert worst_comp < 0.5 * worst_base, (worst_comp, worst_base)
    assert model.details["hysteresis"]["held_out"]  # chosen on held-out data
