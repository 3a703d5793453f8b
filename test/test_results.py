"""The reproduction report: metrics helpers, markdown rendering, CLI hooks (fast)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from piezo_openloop.io import RunData
from piezo_openloop.workflows.results import handler, hysteresis_percent, register, render_markdown


def _loop_run(gap: float) -> RunData:
    t = np.arange(2000) / 100.0
    r = 10e-6 * (1 - np.abs(2 * ((t / 20.0) % 1.0) - 1))
    d = np.sign(np.gradient(r))
    y = r - 0.5 * gap * d * np.sin(np.pi * r / 10e-6)  # branches apart by gap at mid
    return RunData(time=t, reference=r, displacement=y, sample_rate_hz=100.0)


def test_hysteresis_percent_is_the_largest_branch_gap_over_the_stroke():
    run = _loop_run(2e-6)
    assert abs(hysteresis_percent(run) - 100 * 2e-6 / np.ptp(run.displacement)) < 0.5
    assert hysteresis_percent(_loop_run(0.0)) < 1e-9


def _unshaped(overshoot_pct: float, settling_ms: float) -> dict:
    return {"overshoot_pct": overshoot_pct, "settling_ms": settling_ms}


def _vib(v_pct: float, overshoot_pct: float = 0.1, settling_ms: float = 5.0) -> dict:
    """Residual-vibration figures of a shaped step (figures.residual_vibration_figures)."""
    return {
        "v_pct": v_pct,
        "taps_pct": v_pct,
        "a_res_um": 0.2 * v_pct,
        "a_res_se_um": 0.004,
        "unshaped_um": 20.0,
        "span_ms": 2.0,
        **_unshaped(overshoot_pct, settling_ms),
    }


def _figures():
    br = {"rising": (-0.5, 0.8), "falling": (-0.2, 1.4)}
    b = {
        "report": "identified model",
        "hold_s": 1200.0,
        "hysteresis": {"90 V": {"stroke_um": 120.0, "baseline": br, "compensated": br,
                                "compensated_0V_floor": br, "min_drive_v": -14.1}},
        "creep_um": {"baseline": 5.5, "linear": 0.1, "log": 0.5},
        "log_fit": 90.0,
        "shaping": {"none": _unshaped(70.0, 50.0), "zvd": _vib(0.4), "zvd_wn+10%": _vib(2.3),
                    "zv_wn+10%": _vib(15.0)},
        "rate": {0.1: {"baseline": (10.0, 20.0), "compensated": (1.0, 2.0)}},
    }  # fmt: skip
    c = {
        "report": "identified model",
        "hold_s": 600.0,
        "hysteresis_pct": (20.0, 2.0),
        "creep_pct": (40.0, 1.0),
        "shaping": {
            "none": _unshaped(62.0, 70.0),
            "2 impulses (zv)": _vib(8.0, 7.7, 48.5),
            "3 impulses (zvd)": _vib(3.0, 0.3, 20.0),
        },
        "resonance_db": {"none": 26.0, "2 impulses (zv)": 11.7, "3 impulses (zvd)": 0.5},
        "dynamics": {
            "zeta": 0.106,
            "zeta_sigma": 0.004,
            "f_hz": 464.1,
            "plant_zeta": 0.016,
            "plant_f_hz": 477.5,
        },
    }
    return b, c


def test_render_marks_met_and_missed_targets():
    text = render_markdown(*_figures())
    assert "| linear (cantilever form) | +0.100 | met |" in text
    assert "+0.500 | **missed** |" in text  # log controller above 0.3 um
    assert "| 90 V | 120.0 | falling | -0.20 .. +1.40 | -0.20 .. +1.40 | **missed**" in text
    assert "| 90 V | 120.0 | rising | -0.50 .. +0.80 | -0.50 .. +0.80 | met" in text
    assert "| -0.20 .. +1.40 | -14.1 |" in text  # the lowest drive voltage
    assert "Resonance peak below 2 dB with 3 impulses: met." in text


def test_vibration_rows_are_residual_vibration_and_can_fail():
    """The bimorph vibration rows judge the residual vibration V (not the overshoot,
    0.1 % in every row here): the detuned ZV row at 15 % misses ZVD's 5 %."""
    text = render_markdown(*_figures())
    assert "| zvd | 0.40 | 0.40 | 0.080 +- 0.004 | 2.00 | 0.100 | 5.00 | met (<= 0.6 %) |" in text
    assert "| zvd_wn+10% | 2.30 |" in text and "met (<= 5 %) |" in text
    assert "| zv_wn+10% | 15.00 |" in text and "**missed** (<= 5 %) |" in text
    b, c = _figures()
    b["shaping"]["zvd"] = _vib(0.9)
    assert "| zvd | 0.90 |" in render_markdown(b, c) and "**missed** (<= 0.6 %)" in render_markdown(
        b, c
    )


def test_every_cantilever_paper_row_says_met_or_missed():
    text = render_markdown(*_figures())
    section = text[text.index("## Cantilever preset") :]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r][1:]
    paper_rows = [r for r in rows if "(not a paper figure)" not in r]
    assert len(paper_rows) >= 10
    for row in paper_rows:
        assert (
            row.rstrip(" |").endswith(("met", "**missed**"))
            or "| met (" in row
            or ("**missed** (" in row)
        ), row
    assert (
        "| step overshoot %, 2 impulses (zv) | negligible (<= 1 %) | | 7.70 | **missed** |" in text
    )
    assert "| resonance peak dB, 2 impulses (zv) | < 2 | | 11.70 | **missed** |" in text
    assert "| resonance peak dB, none | > 20 | | 26.00 | met |" in text
    assert "0.1060 +- 0.0040 | **missed** (zeta within 3 sigma) |" in text


def test_the_opening_says_structure_and_sample():
    text = render_markdown(*_figures())
    opening = text[: text.index("## Bimorph preset")]
    assert "not an inverse crime" not in text
    for words in (
        "*Foreign structure*",
        "*Own structure*",
        "*In sample*",
        "`bouc_wen`",
        "bimorph_shaped_pi.yaml",
    ):
        assert words in opening, words


def test_cli_hooks(tmp_path, monkeypatch):
    parser = argparse.ArgumentParser()
    register(parser)
    with pytest.raises(SystemExit):  # --out is required: docs/results.md is not a default
        parser.parse_args(["--quick"])
    args = parser.parse_args(["--out", str(tmp_path / "r.md"), "--quick"])
    assert args.quick and args.out.endswith("r.md")
    monkeypatch.setattr(
        "piezo_openloop.workflows.results.command.generate", lambda out, quick: tmp_path / "r.md"
    )
    assert handler(args) == 0


def test_render_appends_the_thesis_section_and_the_shaping_diagnosis():
    b, c = _figures()
    b["shaping_diagnosis"] = {"default_slew": {"zv": _vib(1.6), "zvd": _vib(2.0)}}
    text = render_markdown(b, c, "## Closed-loop PI baseline\n\n![x](results/a.png)\n")
    assert text.rstrip().endswith("![x](results/a.png)")
    assert "residual vibration grows to zv 1.60 %, zvd 2.00 % of the unshaped step's" in text
    assert "## Closed-loop PI baseline" not in render_markdown(*_figures())


def test_generate_links_the_thesis_plots_under_results(tmp_path, monkeypatch):
    from piezo_openloop.workflows.results import command

    b, c = _figures()
    monkeypatch.setattr(command, "bimorph_results", lambda quick: b)
    monkeypatch.setattr(command, "cantilever_results", lambda quick: c)
    seen = []
    monkeypatch.setattr(command, "thesis_section", lambda p: seen.append(p) or "## thesis\n")
    # every study section stands in: the real ones run the foreign-actuator benchmark and
    # the diagnosis matrix (tens of minutes; `make results` runs them)
    monkeypatch.setattr(command, "identification_section", lambda progress: "## identification\n")
    monkeypatch.setattr(command, "out_of_sample_section", lambda: "## out of sample\n")
    monkeypatch.setattr(command, "diagnosis_section", lambda progress: "## diagnosis\n")
    robustness = {"bimorph": {"f_hz": 500.0, "zeta": 0.025, "step_um": 30.0, "rows": []}}
    monkeypatch.setattr(command, "shaper_robustness_figures", lambda: robustness)
    path = command.generate(tmp_path / "docs" / "results.md")
    assert seen == [tmp_path / "docs" / "results.md"]
    text = path.read_text()
    assert text.rstrip().endswith("## thesis")
    assert text.index("## identification") < text.index("## out of sample")
    assert text.index("## out of sample") < text.index("## diagnosis") < text.index("## thesis")
    assert text.index("## Shaper robustness") < text.index("## out of sample")
    assert "bimorph: mode 500.0 Hz, zeta 0.025, 30 um step." in text
    seen.clear()
    command.generate(tmp_path / "q.md", quick=True)
    assert seen == []  # --quick leaves the ~100 s study out


def test_render_explains_the_hold_loop_with_the_pid_comparison():
    b, c = _figures()
    b["creep_um"]["log_pid_holds"] = -8.0
    b["hold_loops"] = {
        "log_fit_pid": 50.0,
        "reversals": {"slowing": 0.0, "pid": 0.57},
        "volts_30um": {"slowing": (26.1, 24.0), "pid": (25.7, 18.0)},
    }
    text = render_markdown(b, c)
    assert "per-sample PID holds (5 targets; mean log fit 50.0 %) | -8.000 | (comparison) |" in text
    assert "turns back on 57 % of its steps, against 0 % for the slowing loop" in text
    assert "(25.70 -> 18.00 V from 10 s to the end, against 26.10 -> 24.00 V)" in text
    assert "per-sample PID holds" not in render_markdown(*_figures())


def test_the_diagnosis_section_says_when_the_real_data_is_missing(tmp_path):
    from piezo_openloop.workflows.results.command import missing_data_note

    note = missing_data_note(tmp_path / "yan9a")
    assert "the data was missing" in note and str(tmp_path / "yan9a") in note
