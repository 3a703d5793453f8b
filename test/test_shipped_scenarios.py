"""Every shipped scenario (config/scenarios/*.yaml, discovered, so a new one is covered)
beats its all-stages-bypassed baseline under the default configuration (shipped model,
default chain, default driver -30..150 V), offline, and the drive never sits at a
driver limit (issue 14), except briefly at the floor for a reference below the rest
position (the identification records continued to -15 V).

The error metric follows the kind of the scenario (compare.scenario.KIND_OF_TYPE):

- step, staircase (``step``) and a constant reference (``hold``): the RMS error.  The
  largest error of a step is the jump itself, the same for any causal chain;
- triangles, sines, piecewise-linear (``periodic``): the largest error, % of stroke (the
  papers' figure);
- chirp, multisine (``sweep``): the largest error.  A sweep is for the resonance peak;
  its RMS error is set by the shaper's delay (ZVD: half a mode period) and by this plant's
  Bouc-Wen ratcheting under thousands of small cycles, which no rate-independent model
  with closed loops follows.

Runs longer than :data:`MAX_DURATION_S` are cut there (the 1200 s creep hold: its first
30 s); sample rates are the scenarios' own.  About 15 s in all.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.compare.scenario import KIND_OF_TYPE
from piezo_openloop.core import metrics
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.params.resources import config_dir
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import STAGES

OFF = {s: {"enabled": False} for s in STAGES}
MAX_DURATION_S = 30.0
SCENARIOS = sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))
METRIC_OF_KIND = {"step": "rms", "hold": "rms", "periodic": "max", "sweep": "max"}


def _error(data, metric: str) -> float:
    e = data.displacement - data.reference
    return float(np.sqrt(np.mean(e**2)) if metric == "rms" else np.max(np.abs(e)))


def test_the_scenarios_are_discovered():
    assert len(SCENARIOS) >= 16 and {"sweep", "creep_hold_1200s", "staircase"} <= set(SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenario_beats_its_baseline_unsaturated(name):
    scenario = subtree(resolve_run("default", name)["reference_generator"], "scenario")
    cut = {}
    if float(scenario["duration_s"]) > MAX_DURATION_S:
        cut = {"reference_generator": {"scenario": {"duration_s": MAX_DURATION_S}}}
    run = resolve_run("default", name, cut)
    driver = run["actuator_driver"]
    v_min, v_max = driver["limits.v_min"], driver["limits.v_max"]
    assert v_min <= -30.0 and v_max >= 150.0  # the default driver's range or wider
    compensated = simulate_run(run)
    baseline = simulate_run(resolve_run("default", name, {**OFF, **cut}))
    metric = METRIC_OF_KIND[KIND_OF_TYPE[scenario["type"]]]
    err_c, err_b = _error(compensated, metric), _error(baseline, metric)
    assert err_c < err_b, f"{name}: {metric} error {err_c:.3g} m vs baseline {err_b:.3g} m"
    shares = metrics.saturation_shares(compensated.voltage, v_min, v_max)
    if np.min(compensated.reference) < 0.0:
        # below the rest position (the identification records continued to -15 V):
        # how far the actuator reaches at the -30 V floor depends on its history, so the
        # compensated drive may touch the floor at the bottom; it must stay brief
        assert shares["v_max"] == 0.0 and shares["v_min"] < 0.01, f"{name}: {shares}"
    else:
        assert shares == {"v_min": 0.0, "v_max": 0.0}, f"{name}: drive at a limit {shares}"


def test_the_zero_floor_drive_means_a_zero_floor():
    """docs/results.md's "0 V floor" column: the default floor is -30 V, so the column's
    runs must force v_min = 0 V (workflows.experiments.ZERO_FLOOR_DRIVE)."""
    from piezo_openloop.identify.model_io import read_model
    from piezo_openloop.workflows.experiments import (
        ZERO_FLOOR_DRIVE,
        compensated_run,
        triangle,
    )

    model = read_model(config_dir() / "models" / "bimorph.yaml").params
    stages = ("creep", "hysteresis")
    scen = {**triangle(80e-6), "duration_s": 10.0}
    floor = compensated_run(model, scen, stages=stages, driver_limits=ZERO_FLOOR_DRIVE)
    free = compensated_run(model, scen, stages=stages)
    assert float(np.min(free.drive_voltage)) < -1.0  # the compensator asks for < 0 V
    assert float(np.min(floor.drive_voltage)) == 0.0  # ... and gets 0 V
    assert float(np.max(floor.drive_voltage)) == pytest.approx(np.max(free.drive_voltage))


def test_simulate_and_compare_warn_when_the_drive_sits_at_the_floor(tmp_path, capsys):
    """triangle_60v with a 0 V floor: the issue's case (the compensated triangle worse
    than the baseline, the drive at 0 V for part of the run); shortened to one period."""
    from piezo_openloop.cli.main import main

    sim = ["simulate", "--scenario", "triangle_60v"]
    short = ["--set", "reference_generator:scenario.duration_s=10.0"]
    floor = ["--set", "actuator_driver:limits.v_min=0.0"]
    comp, base = tmp_path / "comp", tmp_path / "base"  # bags: they keep the configuration
    assert main([*sim, *short, *floor, "--out", str(comp)]) == 0
    out = capsys.readouterr()
    assert "warning: drive saturated" in out.err and "v_min = 0 V" in out.err
    bypass = ["--bypass", ",".join(STAGES)]
    assert main([*sim, *short, *floor, *bypass, "--out", str(base)]) == 0
    capsys.readouterr()
    assert main(["compare", str(comp), "--baseline", str(base)]) == 0
    out = capsys.readouterr()
    assert f"{comp}: at driver limits" in out.out
    assert f"{comp}: warning: drive saturated" in out.err
