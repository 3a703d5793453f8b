"""The identification benchmark of issue 23 (``workflows/studies/identification_benchmark``)
in its quick form (3 foreign actuators at 1..2 kHz, seed TEST_SEED): it runs end to end,
the yardstick is sane (the peer beats the baseline on the periodic references), the
residual-vibration metric can fail (a detuned shaper raises it), the metrics are finite,
and nothing is excluded silently.  Whether the project beats the peer is printed, not
asserted (the lead adds that once the new identification lands)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from piezo_openloop.workflows.studies import identification_benchmark as bench
from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator
from piezo_openloop.workflows.studies.identification_scoring import (
    METRICS,
    PERIODIC,
    score,
    step_metrics,
    step_train,
)


@pytest.fixture(scope="module")
def result():
    return bench.compute(seed=bench.TEST_SEED, quick=True)


def test_seeds_are_kept_apart():
    assert len({bench.DEV_SEED, bench.TEST_SEED, bench.REPORT_SEED}) == 3
    assert bench.TEST_SEED < bench.DEV_SEED < bench.REPORT_SEED


def test_quick_study_runs_and_renders(result, capsys):
    assert len(result["cases"]) == bench.QUICK_CASES
    text = bench.render(result)
    assert "out of sample, foreign structure" in text
    for label in (*PERIODIC, "overshoot", "residual vibration", "drift"):
        assert label in text
    with capsys.disabled():  # the project beside the peer, for the lead (not asserted)
        print("\n" + text)


def test_peer_beats_the_baseline_on_the_periodic_references(result):
    for case in result["cases"]:
        peer, base = (case["methods"][m]["metrics"] for m in ("peer", "baseline"))
        for name in PERIODIC:
            assert peer[name] < base[name], (case["actuator"], name)
    assert result["summary"]["peer_better_than_baseline_periodic"] == bench.QUICK_CASES


def test_metrics_are_finite_and_a_failure_carries_its_message(result):
    for case in result["cases"]:
        for name, method in case["methods"].items():
            values = np.array([method["metrics"][m] for m in METRICS])
            if name != "project" or method["error"] is None:
                assert np.all(np.isfinite(values)), (case["actuator"], name, method["metrics"])
            else:  # a failed identification scores +inf everywhere, with its message
                assert np.all(values == np.inf) and method["error"]
        assert np.isfinite(case["cpu_identify_s"]) and case["cpu_identify_s"] > 0
        assert case["plan_s"] > 60.0


def test_scoring_excludes_nothing_silently(result):
    s = result["summary"]
    assert s["n"] == len(result["cases"])
    failed = [c for c in result["cases"] if c["methods"]["project"]["error"]]
    assert len(s["project_failures"]) == len(failed)
    for m in METRICS:
        for meth in bench.METHODS:
            worst = max(abs(c["methods"][meth]["metrics"][m]) for c in result["cases"])
            assert s["table"][m][meth][1] == worst  # the worst is over every actuator
    if failed:
        assert all(s["table"][m]["project"][1] == np.inf for m in METRICS)
    assert s["better_than_peer"][1] == s["n"]
    d = s["dynamics"]
    below = sum(c["truth"]["below_fs8"][0] for c in result["cases"])
    assert d["cases_below_fs8"] == below


def test_a_detuned_shaper_raises_the_residual_vibration():
    act = ForeignActuator.random(np.random.default_rng([bench.TEST_SEED, 0]), bench.QUICK_FS_HZ)
    records = bench.calibration_records(act, 11)
    tuned = bench.identify_peer(records)
    detuned = copy.deepcopy(tuned)
    detuned["shaper"]["wn"] *= 1.3
    r_tuned = score(act, tuned, 1, quick=True)["residual_um"]
    r_detuned = score(act, detuned, 1, quick=True)["residual_um"]
    assert r_detuned > 1.5 * r_tuned


def test_overshoot_is_in_percent_of_the_reference_step():
    """A 10 % spike after the first step reads 10 %; an achieved step of nearly 0 (a model
    that misses the level) cannot blow the figure up."""
    fs = 2000.0
    ref, steps = step_train(1e-4, fs)
    assert step_metrics(ref.copy(), ref, steps, fs, 200.0, 0.0)[0] < 1e-9
    y = ref.copy()
    y[steps[0] + 2] += 0.1 * (ref[steps[0]] - ref[steps[0] - 1])
    assert abs(step_metrics(y, ref, steps, fs, 200.0, 0.0)[0] - 10.0) < 1e-9
    flat = ref.copy()
    flat[steps[1] :] = ref[steps[0]]  # the second level never reached: the achieved step is 0
    flat[steps[1] + 2] += 1e-7
    assert step_metrics(flat, ref, steps, fs, 200.0, 0.0)[0] < 100.0
