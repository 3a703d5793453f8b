"""The embedded default: `piezo-openloop run` with no options compensates the simulated
bimorph with the models in config/models/bimorph.yaml (offline here, same blocks)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core import metrics
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.registry import STAGES

OFF = {s: {"enabled": False} for s in STAGES}


def test_default_run_builds_every_stage_and_beats_the_baseline():
    run = resolve_run()
    assert all(run[s]["model_file"].endswith("models/bimorph.yaml") for s in OFF)
    compensated = simulate_run(run)
    baseline = simulate_run(resolve_run(overrides=OFF))
    t = compensated.time
    for data in (compensated, baseline):
        assert np.all(np.isfinite(data.displacement))
    # the default scenario is a 60 um step: far less overshoot, smaller final error
    ov_c = metrics.overshoot_percent(t, compensated.displacement, t_step=0.1)
    ov_b = metrics.overshoot_percent(t, baseline.displacement, t_step=0.1)
    assert ov_c < 0.1 * ov_b
    err_c = abs(np.mean(compensated.displacement[-100:] - compensated.reference[-100:]))
    err_b = abs(np.mean(baseline.displacement[-100:] - baseline.reference[-100:]))
    assert err_c < err_b


def test_every_shipped_scenario_resolves_and_has_samples():
    from piezo_openloop.core.reference import reference_signal, sample_count, sample_times
    from piezo_openloop.params.resources import config_dir
    from piezo_openloop.params.schema import subtree

    names = sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))
    assert {"triangle_30v", "triangle_60v", "triangle_90v", "creep_hold_1200s", "sweep"} <= set(
        names
    )
    for name in names:
        gen = resolve_run("default", name)["reference_generator"]
        scenario = subtree(gen, "scenario")
        n = sample_count(scenario, gen["sample_rate_hz"])
        y = reference_signal(scenario, sample_times(min(n, 5000), gen["sample_rate_hz"]))
        assert n > 0 and np.all(np.isfinite(y)) and np.ptp(y) > 0, name


@pytest.mark.parametrize("volts", [30, 60, 90])
def test_shipped_undershoot_triangles_are_the_simulated_identification_records(volts):
    from piezo_openloop.params.schema import subtree
    from piezo_openloop.workflows.experiments import (
        NEGATIVE_DRIVE,
        bypass_gain,
        undershoot_triangle,
    )

    run = resolve_run("default", f"triangle_{volts}v_to_minus15v")
    shipped = subtree(run["reference_generator"], "scenario")
    gain = bypass_gain()
    expected = undershoot_triangle(volts * gain, 15.0 * gain)
    assert shipped["type"] == expected["type"]
    for key in ("times_s", "levels_m"):
        np.testing.assert_allclose(shipped[key], expected[key], rtol=1e-3, atol=1e-9)
    assert run["actuator_driver"]["limits.v_min"] == NEGATIVE_DRIVE["v_min"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"undershoot_v": -1.0}, "undershoot_v"),
        ({"undershoot_v": 40.0}, "undershoot_v"),
        ({"hysteresis_scenario": "square"}, "hysteresis_scenario"),
    ],
)
def test_identification_runs_refuse_bad_arguments_by_name(kwargs, message):
    from piezo_openloop.workflows.experiments import identification_runs

    with pytest.raises(ValueError, match=message):
        identification_runs(**kwargs)
