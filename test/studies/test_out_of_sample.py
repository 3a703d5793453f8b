"""The out-of-sample report section: every trajectory scored, compensated beside the
baseline, in-sample beside out-of-sample, rendered as Markdown; the issue-14 targets
out of sample with the shipped model, the plant's own structure (triangles +-1 % per
branch from rest, creep <= 0.1 um over 60 s, step-train overshoot <= 2 %), on every row
the report has (``compute(quick=True)`` scores the same trajectories as the report);
the headline *shaped_pi* model (a structure the plant does not have) misses the +-1 %
and is held to the lower bar the report states: worst error below 0.35 x the
baseline's."""

from __future__ import annotations

import pytest

from piezo_openloop.workflows.studies import out_of_sample


@pytest.fixture(scope="module")
def figures():
    return out_of_sample.compute(quick=True)


def test_every_trajectory_is_scored_and_beats_its_baseline(figures):
    rows = figures["rows"]
    assert {r["kind"] for r in rows} == {"in sample", "out of sample"}
    assert len(rows) == len(out_of_sample.trajectories(quick=True))
    # the report's rows (quick=False) are the rows tested here
    assert [r[0] for r in out_of_sample.trajectories(quick=False)] == [r["name"] for r in rows]
    assert any("0.05 Hz" in r["name"] for r in rows)
    for r in rows:
        assert r["compensated"]["worst_pct"] < 0.5 * r["baseline"]["worst_pct"], r["name"]
        assert r["at_limits_pct"] == 0.0, r["name"]


def test_a_class_without_the_plants_structure_is_scored_beside(figures):
    """The shipped class (auto) is the plant's own bouc_wen; the forced shaped_pi model of
    the same records is scored too, and still beats the baseline by far."""
    for r in figures["rows"]:
        other = r["other_class_worst_pct"]
        assert other is not None, r["name"]
        assert other < 0.35 * r["baseline"]["worst_pct"], r["name"]
    text = out_of_sample.render(figures)
    assert "shaped_pi worst" in text and "0.35 x the baseline's" in text


def test_out_of_sample_targets_are_met(figures):
    for r in figures["rows"]:
        assert r["compensated"]["worst_pct"] <= out_of_sample.TRIANGLE_TARGET_PCT, r["name"]
    assert len(figures["creep"]) == len(out_of_sample.creep_holds())
    for c in figures["creep"]:
        assert abs(c["compensated_um"]) <= out_of_sample.CREEP_TARGET_UM, c["name"]
        assert abs(c["baseline_um"]) > 10 * out_of_sample.CREEP_TARGET_UM, c["name"]
    steps = figures["steps"]
    assert len(steps["compensated_pct"]) == len(out_of_sample.STEP_TRAIN_UM)
    assert max(steps["compensated_pct"]) <= out_of_sample.OVERSHOOT_TARGET_PCT
    assert min(steps["baseline_pct"]) > 10 * out_of_sample.OVERSHOOT_TARGET_PCT


def test_step_train_residual_vibration_moves_with_the_slew_limit(figures):
    """Residual vibration per step (the shaper robustness study's measure): small with
    the fast driver, larger on some step when the default slew limit spreads the
    impulses (the figure can fail)."""
    steps = figures["steps"]
    assert len(steps["residual_pct"]) == len(out_of_sample.STEP_TRAIN_UM)
    assert max(steps["residual_pct"]) <= out_of_sample.OVERSHOOT_TARGET_PCT
    assert max(steps["default_slew_residual_pct"]) > 2 * max(steps["residual_pct"])


def test_step_overshoots_measure_each_step_of_a_train():
    import numpy as np

    class Run:
        pass

    scen = out_of_sample.step_train()
    run = Run()
    run.time = np.arange(0, scen["duration_s"], 1e-3)
    ref = np.zeros_like(run.time)
    for j, level in enumerate(scen["levels_m"]):
        ref[run.time >= scen["start_time_s"] + j * scen["dwell_s"]] = level
    bump = np.zeros_like(ref)
    k = np.searchsorted(run.time, scen["start_time_s"] + 2 * scen["dwell_s"]) + 5
    bump[k] = -0.1 * (scen["levels_m"][1] - scen["levels_m"][2])  # 10 % past 25 um, falling
    run.displacement = ref + bump
    over = out_of_sample.step_overshoots(run, scen)
    assert over == pytest.approx([0.0, 0.0, 10.0, 0.0], abs=1e-9)


def test_render_has_one_table_row_per_trajectory(figures):
    text = out_of_sample.render(figures)
    assert text.startswith("## Out of sample")
    assert text.count("| out of sample |") == len(figures["rows"]) - 1
    # a target per row for each structure, one per creep hold, two for the step train
    assert (
        text.count("| met |") + text.count("| not met |")
        == 2 * len(figures["rows"]) + len(figures["creep"]) + 2
    )


def test_render_says_when_the_real_data_is_missing(figures):
    text = out_of_sample.render({**figures, "real_data": {"missing": "/nowhere/yan9a"}})
    assert "the data was missing (no model.csv at `/nowhere/yan9a`)" in text


def test_the_real_data_line_names_the_class_chosen(yan9a_dir, monkeypatch):
    """The report's yan9a line names the class identify chose on model.csv (the
    rate-dependent modified PI, README), not the model file's type key, which is
    ``rate_dependent_pi`` for both rate classes."""
    monkeypatch.setattr(out_of_sample, "REAL_DATA", yan9a_dir)
    real = out_of_sample._real_data()
    assert real["model"] == "rate_dependent_modified_pi", real
    assert real["fit_out_of_sample_pct"] > 97.5
