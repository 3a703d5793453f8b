"""`demo` uses the shipped models unless asked to re-identify, the headline first: a
structure the plant does not have (shaped PI on the Bouc-Wen bimorph), then the plant's
own (bouc_wen), each labelled (no graph run here: the graph runs are replaced by a
stand-in that records what it was given).  The comparison table says the structures,
the sample and what the triangle's second set of figures leaves out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import piezo_openloop.workflows.demo as demo
from piezo_openloop.io import RunData
from piezo_openloop.params.resources import config_dir


class _Stop(Exception):
    pass


def test_demo_copies_the_shipped_model_and_does_not_identify(tmp_path, monkeypatch, capsys):
    def no_identify(*args, **kwargs):
        raise AssertionError("identify_preset called without --reidentify")

    seen = []

    def record(run, bag, scenario_name=""):
        seen.append((Path(bag).name, run["hysteresis_inverse"].get("enabled")))
        raise _Stop

    monkeypatch.setattr(demo, "identify_preset", no_identify)
    monkeypatch.setattr(demo, "run_graph", record)
    with pytest.raises(_Stop):
        demo.run_demo(tmp_path / "out")
    for name in ("bimorph_shaped_pi", "bimorph"):
        shipped = (config_dir() / "models" / f"{name}.yaml").read_text(encoding="utf-8")
        copy = tmp_path / "out" / f"model_{name}.yaml"
        assert copy.read_text(encoding="utf-8") == shipped
    assert "the shipped" in capsys.readouterr().out
    assert seen == [("triangle_baseline", False)]  # the first run: all stages bypassed


def test_the_headline_model_is_a_structure_the_plant_does_not_have(tmp_path, capsys):
    models = demo._models(tmp_path, "bimorph", False, print)
    (first, first_file), (second, second_file) = models
    assert first == "shaped_pi (a structure the plant does not have)"
    assert first_file.name == "model_bimorph_shaped_pi.yaml"
    assert second == "bouc_wen (the plant's own structure: best case)"
    assert second_file.name == "model_bimorph.yaml"


def test_the_triangle_is_scored_whole_and_the_transient_is_said():
    """The whole run is scored (the ring of the jump to the start included); the
    figures from 0.1 s on are beside it, named so."""
    t = np.arange(0, 10.0, 1e-3)
    r = 20e-6 + 80e-6 * (1 - np.abs(2 * ((t / 10.0) % 1.0) - 1))
    y = r + np.where(t < 0.05, 17e-6 * np.cos(2 * np.pi * 500 * t), 0.0)
    run = RunData(time=t, reference=r, displacement=y, sample_rate_hz=1000.0)
    f = demo.figures(run, "triangle")
    assert f["error_max_um"] == pytest.approx(17.0, abs=0.1)
    assert f["error_max_um_from_0.1s"] == pytest.approx(0.0, abs=1e-9)
    text = demo.comparison_text(
        [("triangle", k, [v, v]) for k, v in f.items()], ["baseline", "shaped_pi"], ["x"]
    )
    assert "from 0.1 s on" in text and "rings the mode first" in text
    assert "out of sample" in text and "shaped_pi: x" in text
