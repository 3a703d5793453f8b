"""The out-of-sample report section: every trajectory scored, compensated beside the
baseline, in-sample beside out-of-sample, rendered as Markdown."""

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
    for r in rows:
        assert r["compensated"]["worst_pct"] < 0.5 * r["baseline"]["worst_pct"], r["name"]
        assert r["at_limits_pct"] == 0.0, r["name"]


def test_render_has_one_table_row_per_trajectory(figures):
    text = out_of_sample.render(figures)
    assert text.startswith("## Out of sample")
    assert text.count("| out of sample |") == len(figures["rows"]) - 1
