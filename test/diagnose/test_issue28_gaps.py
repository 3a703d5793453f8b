"""Issue 28 on the foreign family: the rerun judged on the named effects' part (a broken
model file moves it) and the pair row (creep + thermal drift both on)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from piezo_openloop.diagnose import diagnose
from piezo_openloop.diagnose.disagreement import rerun
from piezo_openloop.identify import identify_model
from piezo_openloop.workflows.studies.diagnosis_render import is_hit
from piezo_openloop.workflows.studies.foreign_pairs import PAIR, make_pair_case
from piezo_openloop.workflows.studies.foreign_plants import ROWS, identify_nominal, make_case

SEED = 2026  # the tests' seed (not the report's 17, nor the development seed 5)


@pytest.fixture(scope="module")
def creep_diagnosis():
    """A creep case of the tests' seed (index 4) whose first name is creep."""
    case = make_case("creep", np.random.default_rng([SEED, ROWS.index("creep"), 4]))
    d = diagnose(case.measured, identify_nominal(case, identify_model),
                 references=case.references)  # fmt: skip
    assert d.names[:1] == ["creep"], d.names
    return d


def _rerun(d, model_out):
    from piezo_openloop.diagnose.augmented import static_refit_basis
    from piezo_openloop.diagnose.effects import Record
    from piezo_openloop.diagnose.events import validation_masks
    from piezo_openloop.diagnose.local import find_events
    from piezo_openloop.diagnose.predictor import ModelPredictor

    ts = 1.0 / d.sample_rate_hz
    v = d.voltage
    _, _, _, units = validation_masks(v, 8, find_events(v, d.measured, d.sample_rate_hz))
    rec = Record(d.time, v, d.measured, None, ts, ModelPredictor(d.model_in, ts), d.train,
                 units=units)  # fmt: skip
    import dataclasses

    rec = dataclasses.replace(rec, nuisance=static_refit_basis(rec))
    return rerun(model_out, rec, d.predicted_before, d.predicted_after, d.holdout,
                 d.effects, d.noise_floor_m)  # fmt: skip


def test_the_rerun_halves_the_creep_part_and_a_broken_file_does_not(creep_diagnosis):
    d = creep_diagnosis
    assert d.rerun["halved"] and d.rerun["effect_ratio"] <= 0.5, d.rerun
    again = _rerun(d, d.model_out)
    assert again["effect_ratio"] == pytest.approx(d.rerun["effect_ratio"], rel=1e-6)
    broken = copy.deepcopy(d.model_out)
    broken.pop("creep", None)  # the creep the diagnosis wrote, dropped
    bad = _rerun(d, broken)
    assert not bad["halved"] and bad["effect_ratio"] > 0.9, bad
    assert bad["why_not"]


def test_the_pair_case_has_both_effects_on():
    case = make_pair_case(np.random.default_rng([SEED, 10, 0]))
    m = case.measured
    assert set(case.plant.effect["names"]) == set(PAIR)
    with_both = case.plant.noise_free(m.time, m.voltage, m.temperature)
    for name in PAIR:
        plant = copy.deepcopy(case.plant)
        plant.effect = {**plant.effect, "names": [n for n in PAIR if n != name]}
        alone = plant.noise_free(m.time, m.voltage, m.temperature)
        size = float(np.sqrt(np.mean((with_both - alone) ** 2)))
        assert size > 4.0 * case.plant.noise_m, (name, size / case.plant.noise_m)


def test_a_pair_is_a_hit_only_when_both_are_named():
    row = "+".join(PAIR)
    assert is_hit(row, ["thermal_drift", "static_gain", "creep"])
    assert not is_hit(row, ["thermal_drift"]) and not is_hit(row, ["creep", "hysteresis"])
    assert is_hit("none", []) and not is_hit("none", ["creep"])
    assert is_hit("creep", ["creep", "thermal_drift"]) and not is_hit("creep", ["static_gain"])
