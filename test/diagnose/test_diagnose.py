"""Model-discrepancy workflow on simulated runs with one (or two) hidden effects.

The nominal model is identified (hysteresis part) from a calibration triangle of a plant
with every effect off; the measured runs switch exactly the effect under test on, with
other plant parameters and noise seeds than the development runs of the workflow.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezo_openloop.diagnose import diagnose
from piezo_openloop.diagnose.cli import handler, register
from piezo_openloop.diagnose.report import report_dict, write_model_out
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.identify import identify_model, write_model
from piezo_openloop.io import load_run
from piezo_openloop.params.files import deep_merge, load_params
from piezo_openloop.workflows.experiments import BYPASS

GAIN = 120e-6 / 90.0  # m/V of the bimorph bypass
BASE = {  # every effect off; a PI plant (the model class can explain it)
    "creep": {"enabled": False},
    "mechanics": {"enabled": False},
    "electronics": {"bandwidth_hz": 0.0, "saturation_enabled": False},
    "hysteresis": {
        "model": "pi",
        "output_quadratic_per_m": 0.0,
        "pi": {
            "thresholds_v": [0.0, 12.0, 25.0, 40.0, 55.0],
            "weights_m_per_v": [1.0e-6, 0.2e-6, 0.12e-6, 0.08e-6, 0.04e-6],
        },
    },
}
STAIRS = {
    "type": "staircase",
    "levels_m": [25e-6, 70e-6, 45e-6, 95e-6, 15e-6, 60e-6],
    "dwell_s": 2.5,
    "start_time_s": 0.3,
    "duration_s": 15.3,
}
SINE = {"type": "sine", "amplitude_m": 40e-6, "frequency_hz": 1.5, "duration_s": 6.0}
FAST = {
    "type": "staircase",
    "levels_m": [25e-6, 55e-6, 35e-6, 65e-6, 45e-6, 15e-6],
    "dwell_s": 0.12,
    "start_time_s": 0.04,
    "duration_s": 0.76,
}
CASES = {  # effect: (plant overrides, scenario, sample rate Hz)
    "creep": ({"creep": {"enabled": True, "lambda_per_decade": 0.06}}, STAIRS, 100.0),
    "vibration": (
        {"mechanics": {"enabled": True, "natural_frequency_hz": [380.0], "damping_ratio": [0.03]}},
        FAST,
        4000.0,
    ),
    "rate_dependence": ({"electronics": {"bandwidth_hz": 3.0}}, SINE, 200.0),
    "hysteresis_asymmetry": ({"hysteresis": {"output_quadratic_per_m": 1500.0}}, STAIRS, 100.0),
    "thermal_drift": (
        {
            "thermal": {
                "profile": "ramp",
                "ramp_c_per_s": 0.4,
                "ramp_duration_s": 20.0,
                "gain_per_k": -0.008,
            }
        },
        STAIRS,
        100.0,
    ),
    "time_delay": ({"sensor": {"delay_samples": 2}}, SINE, 200.0),
    "static_gain": ({"gain_scale": 0.92}, STAIRS, 100.0),
}
# The amplifier's lag acts on the voltage before the hysteresis; the catalogue's
# rate_dependence stage (bimorph paper, G[P[x]]) after it: the order mismatch leaves
# real structure that further effects take up (known weakness, see the report).
SECOND_EFFECT_EXPECTED = {"rate_dependence"}
CHAIN_STAGE = {  # effects whose section a compensator stage reads
    "creep": "creep_compensator",
    "vibration": "input_shaper",
    "rate_dependence": "hysteresis_inverse",
    "hysteresis_asymmetry": "hysteresis_inverse",
    "static_gain": "hysteresis_inverse",
}


def _run(scenario, fs, plant, seed, stages=None):
    over = dict(BYPASS)
    over.update(stages or {})
    over["plant_simulator"] = {"preset": "bimorph", "seed": seed, "plant": plant}
    over["reference_generator"] = {"scenario": scenario}
    over["*"] = {"sample_rate_hz": fs}
    return simulate_run(resolve_run("default", None, over))


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    tri = {"type": "triangle", "amplitude_m": 85 * GAIN, "frequency_hz": 0.1, "duration_s": 20.0}
    cal = _run(tri, 50.0, BASE, 501)
    model = identify_model([("hysteresis", cal)], ["hysteresis"])
    path = tmp_path_factory.mktemp("nominal") / "model.yaml"
    write_model(model, path)
    return model.params, path


def _tracking_rms(model_file, scenario, fs, plant, seed):
    """RMS error (m) of the compensated chain with the stages the model file has."""
    params = load_params(model_file)
    stages = {"hysteresis_inverse": {"enabled": True, "model_file": str(model_file)}}
    if "creep" in params:
        stages["creep_compensator"] = {"enabled": True, "model_file": str(model_file)}
    if "shaper" in params:
        stages["input_shaper"] = {"enabled": True, "model_file": str(model_file)}
    r = _run(scenario, fs, plant, seed, stages)
    return float(np.sqrt(np.mean((r.displacement - r.reference) ** 2)))


@pytest.mark.parametrize("effect", list(CASES))
def test_hidden_effect_is_named_and_the_gap_shrinks(effect, nominal, tmp_path):
    params, nominal_file = nominal
    extra, scenario, fs = CASES[effect]
    plant = deep_merge(BASE, extra)
    d = diagnose(_run(scenario, fs, plant, 777), params)
    assert d.names and d.names[0] == effect, d.names
    if effect not in SECOND_EFFECT_EXPECTED:
        assert d.names == [effect], d.names
    floor = 1.5 * max(d.noise_floor_m, 1e-9)
    assert d.holdout_rms_after <= max(0.5 * d.holdout_rms_before, floor)
    assert d.residual_rms_after < d.residual_rms_before
    rep = report_dict(d)
    assert rep["effects"][0]["name"] == effect and 0 < rep["effects"][0]["score"] <= 1
    assert rep["effects"][0]["where"]
    json.dumps(rep)  # plain values
    out = write_model_out(d, tmp_path / "augmented.yaml")
    before = _tracking_rms(nominal_file, scenario, fs, plant, 778)
    after = _tracking_rms(out, scenario, fs, plant, 778)
    if effect in CHAIN_STAGE:
        assert after < 0.8 * before, (before, after)
    else:  # no stage reads a temperature or undoes a delay: written under diagnosed.*
        assert load_params(out)["diagnosed"][effect]
        assert after <= 1.05 * before


def test_two_hidden_effects_are_found_in_turn(nominal):
    """Delay + gain on a staircase (on a single-frequency sine a delay is an elliptic
    loop that the ``hysteresis`` refinement also draws: not separable there)."""
    params, _ = nominal
    plant = deep_merge(BASE, {"sensor": {"delay_samples": 3}, "gain_scale": 1.07})
    d = diagnose(_run(STAIRS, 100.0, plant, 913), params)
    assert set(d.names[:2]) == {"time_delay", "static_gain"}, d.names
    assert d.holdout_rms_after <= 0.5 * d.holdout_rms_before


def test_creep_and_static_gain_are_both_named_and_both_compensated(nominal, tmp_path):
    """Creep + a +7 % gain on a 2.5 s-dwell staircase: the creep's shape is fitted within
    the holds (its level by its reference time), so the gain is left to static_gain;
    both go to sections a stage reads, and the compensation rerun with the augmented
    model tracks better than with the nominal one."""
    params, nominal_file = nominal
    plant = deep_merge(
        BASE, {"creep": {"enabled": True, "lambda_per_decade": 0.06}, "gain_scale": 1.07}
    )
    d = diagnose(_run(STAIRS, 100.0, plant, 913), params)
    assert set(d.names[:2]) == {"creep", "static_gain"}, d.names
    assert d.holdout_rms_after <= 0.5 * d.holdout_rms_before
    assert {e["written_to"] for e in d.effects[:2]} == {"creep", "hysteresis"}
    out = write_model_out(d, tmp_path / "augmented.yaml")
    before = _tracking_rms(nominal_file, STAIRS, 100.0, plant, 914)
    after = _tracking_rms(out, STAIRS, 100.0, plant, 914)
    assert after < 0.5 * before, (before, after)


@pytest.mark.parametrize(
    ("change", "expected"),
    [(0.08, "hysteresis_asymmetry"), (-0.08, "hysteresis_asymmetry"), ("gain", "static_gain")],
)
def test_a_bend_of_the_loop_and_a_gain_are_told_apart_by_their_shape(nominal, change, expected):
    """The foreign plants' bend y + g b (s^2 - s), s = y / g (zero at both ends of the
    range 0..g, g the displacement at full drive), applied to a measured staircase of the
    PI plant, is named hysteresis_asymmetry (not static_gain); a gain change of the same
    run is static_gain (not hysteresis_asymmetry).  The bend is written as a modified PI
    that the inverse stage runs, and it explains the bent record."""
    import dataclasses

    from piezo_openloop.core.hysteresis import HysteresisCompensator

    params, _ = nominal
    run = _run(STAIRS, 100.0, BASE, 4243)
    y = np.asarray(run.displacement, dtype=float)
    g = 90.0 * GAIN
    if change == "gain":
        bent = 1.03 * y
    else:
        s = y / g
        bent = y + g * change * (s * s - s)
    d = diagnose(dataclasses.replace(run, displacement=bent), params)
    assert d.names[:1] == [expected], d.names
    other = ({"static_gain", "hysteresis_asymmetry"} - {expected}).pop()
    assert other not in d.names, d.names
    assert d.holdout_rms_after < 0.3 * d.holdout_rms_before
    if expected == "hysteresis_asymmetry":
        assert d.effects[0]["written_to"] == "hysteresis"
        assert d.model_out["hysteresis"]["type"] == "modified_pi"
        HysteresisCompensator.from_params(d.model_out["hysteresis"])  # the stage can run it


def test_creep_needs_a_hold_to_show_its_drift(nominal):
    """Creep's signature is a drift at a constant drive: on a drive without steps (a
    sine) it is not a candidate, on a staircase it is."""
    from piezo_openloop.diagnose.effects import CATALOGUE, Record
    from piezo_openloop.diagnose.predictor import ModelPredictor

    params, _ = nominal
    for scenario, fs, available in ((SINE, 200.0, False), (STAIRS, 100.0, True)):
        run = _run(scenario, fs, BASE, 4244)
        pred = ModelPredictor(params, 1.0 / fs)
        v, y = run.voltage, run.displacement
        rec = Record(run.time, v, y, None, 1.0 / fs, pred, np.ones(v.size, dtype=bool))
        reason = CATALOGUE["creep"].available(rec)
        assert (reason is None) == available, reason


def test_the_hysteresis_correction_is_fitted_where_the_path_leaves_weights_undetermined():
    """On a staircase's few levels several play operators move together, so the weights'
    least-squares problem is near-singular: the correction is still fitted (the
    undetermined directions get no step) and lowers the training error.  The reference
    staircase of a foreign null case (seed 99, case 2), where a plain solve made the
    error worse and no correction was returned, so the model's own error on the
    references (the catch-all allowance) read 0 for ``hysteresis``."""
    from piezo_openloop.diagnose.effects import CATALOGUE, Record, _sse
    from piezo_openloop.diagnose.events import validation_masks
    from piezo_openloop.diagnose.predictor import ModelPredictor
    from piezo_openloop.diagnose.workflow import AugmentedModel
    from piezo_openloop.workflows.studies.foreign_plants import (
        ROWS,
        identify_nominal,
        make_case,
    )

    case = make_case("none", np.random.default_rng([99, ROWS.index("none"), 2]))
    model = identify_nominal(case, identify_model).params
    ref = case.references[1]  # the staircase
    v, y, fs = ref.voltage, ref.displacement, float(ref.sample_rate_hz)
    train, _, _, units = validation_masks(v, 8)
    pred = ModelPredictor(model, 1.0 / fs)
    rec = Record(ref.time, v, y, None, 1.0 / fs, pred, train, units=units)
    aug = AugmentedModel(rec, {})
    inputs, y0 = aug.stage_inputs()
    eff, tail = CATALOGUE["hysteresis"], aug.tail("hysteresis")
    params = eff.fit(inputs["hysteresis"], tail, rec)
    assert params is not None
    assert _sse(tail(eff.apply(inputs["hysteresis"], params, rec)), rec) < _sse(y0, rec)


BW_STAIRS = {**STAIRS, "levels_m": [25e-6, 70e-6, 45e-6, 110e-6, 15e-6, 60e-6]}


@pytest.fixture(scope="module")
def bimorph_staircase():
    """The bimorph preset's paper experiments, made cheap without changing what they
    identify: the hysteresis triangles (0.1 Hz) decimated from 1 kHz to 200 Hz, the creep
    hold 61 s instead of 300 s (the measured staircase lasts 15 s), the mode's 10 kHz
    step as is; and the measured 200 Hz staircase."""
    from piezo_openloop.workflows import experiments

    def decimated(run, k):
        out = run.select(slice(None, None, k))
        out.sample_rate_hz = run.sample_rate_hz / k
        return out

    runs = [
        (part, run if part == "dynamics" else decimated(run, 5))
        for part, run in experiments.identification_runs(preset="bimorph", creep_hold_s=61.0)
    ]
    run = experiments.open_loop_run(BW_STAIRS, preset="bimorph", seed=6061, sample_rate_hz=200.0)
    return runs, run


def test_bouc_wen_plant_against_a_modified_pi_model_shows_the_hysteresis_shape(
    bimorph_staircase,
):
    """Bimorph preset (Bouc-Wen, creep, mode) against a modified PI identified from its
    own paper experiments: what is left is mostly that model class's loop-shape error
    (Masing's rule; about 1 % of stroke), named as a hysteresis-family effect, not a
    gain.  A further small lag (the plant's 1 kHz amplifier, which the model lacks) may
    follow: it must then be small (< 0.5 % of stroke held-out RMS left).  The correction
    goes to the ``hysteresis`` section only when the inverse stage can run it, and then
    the compensation rerun tracks the staircase better; else (P + dP not monotone: the
    staircase's few levels leave it undetermined between them) the report says why it
    is not compensable."""
    from piezo_openloop.core.hysteresis import HysteresisCompensator
    from piezo_openloop.workflows import experiments

    runs, run = bimorph_staircase
    options = {"hysteresis_model": "modified_pi", "creep_elements": 6}
    nominal = identify_model(runs, options=options).params
    d = diagnose(run, nominal)
    assert d.names and d.names[0] in {"hysteresis", "hysteresis_asymmetry"}, d.names
    assert "static_gain" not in d.names, d.names
    stroke = float(np.ptp(d.measured))
    assert d.holdout_rms_before < 0.02 * stroke
    assert d.holdout_rms_after < 0.005 * stroke
    first = d.effects[0]

    def tracking(model):
        r = experiments.compensated_run(model, BW_STAIRS, seed=6062, sample_rate_hz=200.0)
        return float(np.sqrt(np.mean((r.displacement - r.reference) ** 2)))

    if first["written_to"] == "hysteresis":
        assert first["compensated_by"] == "hysteresis_inverse"
        HysteresisCompensator.from_params(d.model_out["hysteresis"])  # the stage can run it
        before, after = tracking(nominal), tracking(d.model_out)
        assert after < before, (before, after)
    else:
        # not compensable: said so, and the model written keeps the nominal hysteresis
        # (the stage runs what it ran before: the tracking cannot have got worse)
        assert first["written_to"] == f"diagnosed.{first['name']}"
        assert first["compensated_by"].startswith("not compensable: the corrected")
        assert d.model_out["hysteresis"] == nominal["hysteresis"]
        HysteresisCompensator.from_params(d.model_out["hysteresis"])


def test_bouc_wen_plant_against_its_shaped_pi_model_leaves_only_a_small_correction(
    bimorph_staircase,
):
    """The same run against the preset's shaped-PI model (config/models/bimorph_shaped_pi.yaml,
    which ``make models`` identifies from the same paper experiments: shaped PI, which
    follows the Bouc-Wen branch shapes): the held-out residual is below 1.5 % of stroke
    before any correction; whatever is still named is small (a gain within 3 %) and
    lowers it."""
    from piezo_openloop.params.resources import config_dir

    _, run = bimorph_staircase
    d = diagnose(run, load_params(config_dir() / "models" / "bimorph_shaped_pi.yaml"))
    stroke = float(np.ptp(d.measured))
    assert d.holdout_rms_before < 0.015 * stroke
    assert not {"hysteresis", "hysteresis_asymmetry"} & set(d.names), d.names
    for effect in d.effects:
        if effect["name"] == "static_gain":
            assert abs(effect["parameters"]["gain"] - 1.0) < 0.03
    assert d.holdout_rms_after <= d.holdout_rms_before
    assert d.holdout_rms_after < 0.01 * stroke


def test_nothing_is_missing_when_the_model_explains_the_run(nominal):
    params, _ = nominal
    d = diagnose(_run(STAIRS, 100.0, BASE, 4242), params)
    assert d.names == []
    assert report_dict(d)["effects"] == []
    assert d.residual_rms_after == d.residual_rms_before


def test_cli_writes_report_model_and_plots(nominal, tmp_path):
    import argparse

    _, nominal_file = nominal
    extra, scenario, fs = CASES["static_gain"]
    from piezo_openloop.io import write_run_bag

    run = _run(scenario, fs, deep_merge(BASE, extra), 31)
    csv = tmp_path / "run_bag"
    write_run_bag(csv, run)
    parser = argparse.ArgumentParser()
    register(parser)
    args = parser.parse_args(
        [
            "--measured", str(csv), "--model", str(nominal_file),
            "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path / "plots"),
            "--out-model", str(tmp_path / "aug.yaml"),
        ]
    )  # fmt: skip
    assert handler(args) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["effects"][0]["name"] == "static_gain"
    assert rep["model_out"].endswith("aug.yaml")
    assert load_params(tmp_path / "aug.yaml")["hysteresis"]["type"] == "pi"
    assert {p.name for p in (tmp_path / "plots").iterdir()} == {
        "residual.png",
        "spectrum.png",
        "loop.png",
        "disagreement.png",
    }


def test_bad_inputs_raise_value_error(nominal):
    params, _ = nominal
    run = _run(STAIRS, 100.0, BASE, 1)
    with pytest.raises(ValueError, match="static_gain_m_per_v"):
        diagnose(run, {"creep": params.get("creep", {})})
    with pytest.raises(ValueError, match="n_blocks"):
        diagnose(run, params, {"n_blocks": 1})
    with pytest.raises(ValueError, match="run"):
        diagnose("not a run", params)  # type: ignore[arg-type]


@pytest.mark.ros
def test_a_bag_from_the_node_graph_is_a_valid_measured_input(nominal, staircase_graph):
    """The shared graph run of test/conftest.py (the default chain on the bimorph
    preset, which the nominal model does not describe: diagnose has effects to name).
    The nominal model is a PI without creep; the bimorph plant creeps (Kelvin-Voigt
    bank), so creep is named, each effect with the evidence of its signature, and the
    held-out error falls by more than half (measured: 6.2 -> 0.48 um RMS of a 100 um
    stroke)."""
    params, _ = nominal
    _, result = staircase_graph
    run = load_run(result.bag).drop_missing(("reference",))
    d = diagnose(run, params)
    rep = report_dict(d)
    assert rep["residual_rms_after"] <= rep["residual_rms_before"]
    assert rep["holdout_rms_after"] < 0.5 * rep["holdout_rms_before"], rep
    assert "creep" in d.names, d.names
    assert rep["effects"] and all(e["name"] for e in rep["effects"])
    for e in rep["effects"]:
        assert e["evidence"]["present"] or e["evidence"].get("beats_catch_all"), e
        assert e["compensated_by"], e
