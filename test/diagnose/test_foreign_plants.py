"""``diagnose`` on plants it was not developed against (issue 17): the foreign family of
``workflows/studies/foreign_plants.py`` (Preisach hysteresis on a coarse relay grid or a
smooth one, or Duhem hysteresis; log or fractional creep, two modes, a sensor with its
own lag and quantiser) and a single voltage jump that rings a mode.

The full confusion matrix (30 random cases per row, seed 17) is the study
``python -m piezo_openloop.workflows.studies.diagnosis_matrix``: vibration 100 %, thermal
drift 97 %, creep 83 %, none (nothing named) 83 %, saturation 57 %, a lag named first
(rate_dependence or time_delay, one effect to first order) 63 % / 60 % on the two lag
rows; static gain 10 %, asymmetry 17 % (mostly below the model's own error, about 3 %
of stroke, which the references measure; where the effect is at least that error:
3 of 4 and 3 of 7).  Here a fixed sample of another seed (2026,
the first 4 cases of the rows below) keeps the suite fast.  Asserted per row: the hits
this sample shows, but at most the k that the 30-case rate p makes near certain
(P(X >= k) >= 0.9 for X ~ Binomial(4, p)): vibration 4 (p = 1.00), thermal drift 2
(k = 3, the sample shows 2), creep 2 (k = 2, it shows 2), none 2 (k = 2, it shows 3),
saturation 1 (k = 1, it shows 1), a lag named on the time-delay row 1 (k = 1, it shows
3) and on the rate-dependence row 1 (k = 1, it shows 1).  Rows with k = 0 (gain,
asymmetry; rate_dependence by its own name, p = 0.47) are not asserted: their figures
are the study's, not hidden by a weak assert.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.diagnose import diagnose
from piezo_openloop.io.run_data import RunData
from piezo_openloop.workflows.results.command import (
    DIAGNOSIS_TESTED_CASES,
    DIAGNOSIS_TESTED_HITS,
)
from piezo_openloop.workflows.studies import diagnosis_matrix
from piezo_openloop.workflows.studies.foreign_plants import ROWS, first_order, mode_output

SEED = 2026  # not the study's seed
LAG = ("rate_dependence", "time_delay")
# the bars the report states (docs/results.md, "Diagnosis on plants ..."; one source)
CASES = DIAGNOSIS_TESTED_CASES
ROWS_ASSERTED = {k: v for k, v in DIAGNOSIS_TESTED_HITS.items() if k not in LAG}
LAG_ASSERTED = {k: v for k, v in DIAGNOSIS_TESTED_HITS.items() if k in LAG}  # either name


@pytest.fixture(scope="module")
def sample():
    return diagnosis_matrix.compute(CASES, seed=SEED, rows=(*ROWS_ASSERTED, *LAG_ASSERTED))


def test_the_report_states_the_bars_tested_here():
    from piezo_openloop.workflows.results.command import diagnosis_tested_bars

    text = diagnosis_tested_bars()
    assert "none 2" in text and f"{CASES} cases per row" in text
    assert ROWS_ASSERTED == {"none": 2, "creep": 2, "vibration": 4, "thermal_drift": 2,
                             "saturation": 1}  # fmt: skip


def test_the_study_counts_every_case_and_renders(sample):
    assert set(sample["rows"]) <= set(ROWS)
    for row in sample["rows"]:
        assert sum(sample["counts"][row].values()) == CASES
    text = diagnosis_matrix.render(sample)
    assert "| none |" in text and "hit rate" in text


@pytest.mark.parametrize("row", list(ROWS_ASSERTED))
def test_rows_name_the_hidden_effect_first(sample, row):
    """``none``: nothing named (the same actuator, a new signal)."""
    assert sample["counts"][row][row] >= ROWS_ASSERTED[row], sample["counts"][row]


@pytest.mark.parametrize("row", list(LAG_ASSERTED))
def test_a_lag_is_named_first_on_the_lag_rows(sample, row):
    hits = sum(sample["counts"][row][k] for k in LAG)
    assert hits >= LAG_ASSERTED[row], sample["counts"][row]


def test_a_single_jump_that_rings_is_found_from_the_ring_down():
    """A 5 kHz record with one jump that rings a 970 Hz mode (14 um peak to peak for
    about 10 ms, sensor noise 0.1 um): the jump's window is split by octaves of time
    since the jump, so the mode fitted on the first cycles must predict the later ones."""
    fs = 5000.0
    t = np.arange(int(0.4 * fs)) / fs
    v = np.where(t >= 0.1, 60.0, 10.0)
    k = 8e-6 / 50.0
    y = first_order(k * mode_output(v, 970.0, 0.05, 1 / fs), 2500.0, 1 / fs)
    y = y + 0.1e-6 * np.random.default_rng(3).standard_normal(t.size)
    ring = (t >= 0.1) & (t < 0.11)
    assert 12e-6 < np.ptp(y[ring]) < 16e-6
    d = diagnose(RunData(time=t, drive_voltage=v, displacement=y), {"static_gain_m_per_v": k})
    assert d.validation == "single_event"
    assert d.names[:1] == ["vibration"], d.names
    eff = d.effects[0]
    assert abs(eff["parameters"]["wn"] / (2 * np.pi) - 970.0) < 0.2 * 970.0
    assert eff["evidence"]["present"] and eff["evidence"]["test"] == "spectral peak after edges"
    assert eff["written_to"] == "shaper" and eff["compensated_by"] == "input_shaper"
    (win,) = eff["where"]
    assert win["t_start"] == pytest.approx(0.1) and win["t_end"] < 0.13
    assert d.holdout_rms_after < d.holdout_rms_before


def test_real_records_every_named_effect_has_its_evidence_and_lowers_the_error(yan9a_dir):
    """The measured records (``yan9a_dir``, test/conftest.py: skipped when missing,
    failed when missing in CI)."""
    real = diagnosis_matrix.real_data(yan9a_dir)
    assert real["holdout_rms_after_m"] < real["holdout_rms_before_m"]
    for e in real["effects"]:
        assert e["evidence"]["present"] or e["evidence"].get("beats_catch_all"), e
        assert e["where"] and e["compensated_by"]


def test_cli_takes_reference_runs_and_prints_the_evidence(tmp_path, capsys):
    """``diagnose --reference`` on a foreign creep case (lab CSVs): the report carries the
    model's own error on the references, and each effect its evidence and stage."""
    import argparse
    import json

    from piezo_openloop.diagnose.cli import handler, register
    from piezo_openloop.errors import CommandError
    from piezo_openloop.identify import identify_model
    from piezo_openloop.identify.model_io import write_model
    from piezo_openloop.io import write_lab_csv
    from piezo_openloop.workflows.studies.foreign_plants import identify_nominal, make_case

    case = make_case("creep", np.random.default_rng([17, ROWS.index("creep"), 0]))
    write_model(identify_nominal(case, identify_model), tmp_path / "model.yaml")
    write_lab_csv(tmp_path / "measured.csv", case.measured)
    refs = []
    for i, ref in enumerate(case.references):
        write_lab_csv(tmp_path / f"ref{i}.csv", ref)
        refs += ["--reference", str(tmp_path / f"ref{i}.csv")]
    parser = argparse.ArgumentParser()
    register(parser)
    args = parser.parse_args(
        ["--measured", str(tmp_path / "measured.csv"), "--model", str(tmp_path / "model.yaml"),
         "--json", str(tmp_path / "r.json"), *refs]
    )  # fmt: skip
    assert handler(args) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["model_error"]["records"] == len(case.references)
    assert rep["validation"] == "events"
    assert rep["effects"] and rep["effects"][0]["name"] == "creep"
    assert rep["effects"][0]["compensated_by"] == "creep_compensator"
    assert "evidence: log-time trend in holds" in capsys.readouterr().out
    # --anchor: the same run from the model anchored on the references (still creep), and
    # refused with one reference, which leaves none out to choose the anchor on
    anchored = parser.parse_args([*args_list(tmp_path, refs), "--anchor"])
    assert handler(anchored) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["effects"] and rep["effects"][0]["name"] == "creep"
    with pytest.raises(CommandError, match="--anchor: needs two or more --reference"):
        handler(parser.parse_args([*args_list(tmp_path, refs[:2]), "--anchor"]))


def args_list(folder, refs: list[str]) -> list[str]:
    return ["--measured", str(folder / "measured.csv"), "--model", str(folder / "model.yaml"),
            "--json", str(folder / "r.json"), *refs]  # fmt: skip


def _reruns_naming_first(row: str, stage: str, folder) -> list[dict]:
    """The compensation reruns of the tests' cases of ``row`` where ``diagnose`` names
    ``row`` first; each must say that ``stage`` compensates it."""
    named = []
    for index in range(CASES):
        out = diagnosis_matrix.compensation_case(row, SEED, index, folder)
        if out["names"][:1] == [row]:
            assert stage in out["compensated_by"], out
            named.append(out)
    return named


def test_the_compensation_rerun_shrinks_the_drift_within_holds(tmp_path):
    """The gap shrinks where it matters: the augmented model drives the compensator
    chain (``diagnosis_matrix.compensation_case``: the measured run's reference through
    the chain, on the case's noise-free plant).  On the foreign creep cases of the
    tests' seed, every case where ``diagnose`` names creep (written to the model's
    ``creep`` section, read by the creep compensator) tracks with less drift within the
    holds (each hold's mean removed: what a creep compensator acts on) than the nominal
    model.  Measured: seed 2026, cases 0-3: creep named in 2 (0.086 -> 0.041 and
    0.091 -> 0.026 % of the reference's range); seed 99, cases 0-5 (development):
    named in 6 of 6, within-hold drift lower in 6 of 6 (median 0.12 -> 0.04 %)."""
    named = _reruns_naming_first("creep", "creep_compensator", tmp_path)
    assert len(named) >= 2, named
    for out in named:
        assert out["augmented_within_holds"] < out["nominal_within_holds"], out


def test_the_compensation_rerun_shrinks_the_residual_vibration(tmp_path):
    """The same on the foreign vibration cases: where ``diagnose`` names vibration
    (written to the ``shaper`` section, read by the input shaper), the ringing after the
    shaper's span (``*_after_shaper``: within holds, from the augmented shaper's last
    impulse on, the same window for both models) is at most half the nominal model's.
    Measured, seed 99 cases 0-5 (development): vibration named first in 6 of 6, residual
    vibration 1.51 -> 0.27, 0.81 -> 0.11, 0.58 -> 0.07, 1.12 -> 0.05, 2.31 -> 0.08 and
    1.70 -> 0.09 % of the reference's range (5-28 x smaller).  The whole-hold figure
    hardly moves (5.10 -> 5.21 %, ...): it is dominated by the shaper's delay of the
    motion against the raw step, which no feedforward avoids."""
    named = _reruns_naming_first("vibration", "input_shaper", tmp_path)
    assert len(named) >= 3, named
    for out in named:
        assert out["augmented_after_shaper"] < 0.5 * out["nominal_after_shaper"], out
