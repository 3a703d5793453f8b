"""`demo` uses the shipped model unless asked to re-identify (no graph run here: the
graph runs are replaced by a stand-in that records what it was given)."""

from __future__ import annotations

import pytest

import piezo_openloop.workflows.demo as demo
from piezo_openloop.params.resources import config_dir


class _Stop(Exception):
    pass


def test_demo_copies_the_shipped_model_and_does_not_identify(tmp_path, monkeypatch, capsys):
    def no_identify(*args, **kwargs):
        raise AssertionError("identify_preset called without --reidentify")

    def stop(run, bag, scenario_name=""):
        raise _Stop(run["hysteresis_inverse"].get("model_file"))

    monkeypatch.setattr(demo, "identify_preset", no_identify)
    monkeypatch.setattr(demo, "run_graph", stop)
    with pytest.raises(_Stop):
        demo.run_demo(tmp_path / "out")
    shipped = (config_dir() / "models" / "bimorph.yaml").read_text(encoding="utf-8")
    assert (tmp_path / "out" / "model.yaml").read_text(encoding="utf-8") == shipped
    assert "the shipped" in capsys.readouterr().out
