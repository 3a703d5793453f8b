"""The block-swap study of the step train (``workflows/studies/step_blocks``, issue 23): its
creep responses are the model's and the actuator's, and its step scores tell a shaped
chain from an unshaped one (the parts it is built from; the whole study identifies an
actuator twice, which is what the command is for)."""

from __future__ import annotations

import numpy as np

from piezo_openloop.workflows.studies import step_blocks
from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator
from piezo_openloop.workflows.studies.identification_benchmark import TEST_SEED


def _actuator() -> ForeignActuator:
    return ForeignActuator.random(np.random.default_rng([TEST_SEED, 0]), (1000.0, 2000.0))


def test_creep_responses_are_the_banks_and_the_actuators():
    act = _actuator()
    gcr = {"type": "kelvin_voigt", "static_gain": 0.0, "weights": [0.03, 0.01],
           "time_constants": [0.02, 10.0], "sample_period": 1.0 / act.fs}  # fmt: skip
    out = step_blocks.creep_responses(act, {"creep": {"type": "linear", "gcr": gcr}})
    t = np.asarray(step_blocks.CREEP_T_S)
    expected = 0.03 * (1 - np.exp(-t / 0.02)) + 0.01 * (1 - np.exp(-t / 10.0))
    assert np.allclose(out["model"], expected, rtol=1e-12, atol=0)
    # the actuator's creep: increasing from 0, lam at 100 s (its kernel's normalisation)
    assert np.all(np.diff(out["true"]) > 0) and out["true"][0] > 0
    assert out["true"][-1] < act.creep["lambda"]
    assert np.array_equal(step_blocks.creep_responses(act, {})["model"], np.zeros(t.size))


def test_step_scores_tell_a_shaped_chain_from_an_unshaped_one():
    act = _actuator()
    gain = act.stroke_m / (act.v_max - act.v_min)
    bare = {"static_gain_m_per_v": gain}
    wn, zeta = 2 * np.pi * act.modes_hz[0], act.zetas[0]
    shaped = {**bare, "shaper": {"type": "zvd", "wn": wn, "zeta": zeta}}
    over_bare, resid_bare = step_blocks.step_scores(act, bare)
    over_shaped, resid_shaped = step_blocks.step_scores(act, shaped)
    assert resid_shaped < 0.5 * resid_bare
    assert over_shaped < over_bare
