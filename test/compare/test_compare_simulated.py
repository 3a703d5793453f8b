"""compare on bags from the offline simulator: baseline (stages bypassed) against the
chain compensated with a model identified from the simulated paper experiments."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest

from piezo_openloop.compare import cli
from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.identify import identify_model, write_model
from piezo_openloop.io import write_run_bag
from piezo_openloop.params.files import load_params
from piezo_openloop.workflows.experiments import BYPASS, identification_runs

TRIANGLE = {
    "type": "triangle",
    "amplitude_m": 80e-6,
    "offset_m": 20e-6,
    "frequency_hz": 0.5,
    "start_time_s": 0.0,
    "duration_s": 2.0,
}
STEP = {"type": "step", "amplitude_m": 40e-6, "start_time_s": 0.05, "duration_s": 0.5}
CHIRP = {
    "type": "chirp",
    "amplitude_m": 20e-6,
    "offset_m": 30e-6,
    "f_start_hz": 5.0,
    "f_end_hz": 800.0,
    "start_time_s": 0.05,
    "duration_s": 1.5,
}


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("model") / "model.yaml"
    # hysteresis and dynamics only: creep identification needs minutes-long holds
    runs = identification_runs(creep_hold_s=61.0)
    write_model(identify_model(runs, ["hysteresis", "dynamics"]), path)
    return path


def simulated_bag(folder: Path, name: str, scenario: dict, stages: dict, rate: float) -> Path:
    overrides = {
        **stages,
        "reference_generator": {"scenario": scenario},
        "*": {"sample_rate_hz": rate},
    }
    run = resolve_run("default", None, overrides)
    data = simulate_run(run)
    data.run_info = {"config_yaml": run_params_yaml(run), "scenario": name}
    write_run_bag(folder / name, data)
    return folder / name


def compensated(model_file: Path, shaper: bool = True) -> dict:
    stages = {s: {"model_file": str(model_file)} for s in BYPASS}
    stages["creep_compensator"] = {"enabled": False}
    if not shaper:
        stages["input_shaper"] = {"enabled": False}
    return stages


def compare(tmp_path: Path, *argv: str) -> dict:
    parser = argparse.ArgumentParser()
    cli.register(parser)
    out = tmp_path / "cmp.json"
    assert cli.handler(parser.parse_args([*argv, "--json", str(out)])) == 0
    return json.loads(out.read_text())


def is_png(path: Path) -> bool:
    return path.stat().st_size > 5000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_triangle_compensated_error_smaller(tmp_path: Path, model_file: Path) -> None:
    base = simulated_bag(tmp_path, "tri_base", TRIANGLE, BYPASS, 1000.0)
    comp = simulated_bag(tmp_path, "tri_comp", TRIANGLE, compensated(model_file), 1000.0)
    plots = tmp_path / "plots"
    doc = compare(
        tmp_path, str(comp), "--baseline", str(base), "--skip", "0.1", "--plots", str(plots)
    )
    assert doc["scenario"] == {"kind": "periodic", "type": "triangle", "source": "config"}
    assert doc["baseline"]["label"] == "stages off"
    assert doc["runs"][0]["chain"]["input_shaper"] == "zvd"
    b, c = doc["baseline"]["summary"], doc["runs"][0]["summary"]
    assert c["error_max_abs_pct_stroke"] < b["error_max_abs_pct_stroke"]
    assert c["falling_error_max_abs_pct_stroke"] < b["falling_error_max_abs_pct_stroke"]
    assert c["fit_pct"] > b["fit_pct"]
    assert b["stroke_m"] == pytest.approx(80e-6, rel=1e-3)
    names = sorted(Path(p).name for p in doc["plots"])
    assert names == ["error_over_time.png", "hysteresis_loops.png"]
    assert all(is_png(Path(p)) for p in doc["plots"])


def test_step_none_zvd_against_baseline(tmp_path: Path, model_file: Path) -> None:
    base = simulated_bag(tmp_path, "step_base", STEP, BYPASS, 1000.0)
    none = simulated_bag(tmp_path, "step_none", STEP, compensated(model_file, False), 1000.0)
    zvd = simulated_bag(tmp_path, "step_zvd", STEP, compensated(model_file), 1000.0)
    plots = tmp_path / "plots"
    # 80 ms after the step: the ringing, not the (uncompensated) creep that follows
    argv = [str(none), str(zvd), "--baseline", str(base), "--step-window", "0.08"]
    doc = compare(tmp_path, *argv, "--plots", str(plots))
    assert doc["scenario"]["kind"] == "step"
    unshaped, shaped = (entry["steps"][0] for entry in doc["runs"])
    assert doc["runs"][0]["chain"]["input_shaper"] == "off"
    assert shaped["overshoot_pct"] < 0.1 * unshaped["overshoot_pct"]
    assert shaped["settling_time_s"] < unshaped["settling_time_s"]
    base_final = abs(doc["baseline"]["steps"][0]["final_error_m"])
    assert abs(shaped["final_error_m"]) < base_final
    names = sorted(Path(p).name for p in doc["plots"])
    assert names == ["creep_curves.png", "error_over_time.png", "step_responses.png"]
    assert all(is_png(Path(p)) for p in doc["plots"])


def test_chirp_resonance_peak(tmp_path: Path, model_file: Path) -> None:
    base = simulated_bag(tmp_path, "chirp_base", CHIRP, BYPASS, 4000.0)
    comp = simulated_bag(tmp_path, "chirp_comp", CHIRP, compensated(model_file), 4000.0)
    doc = compare(tmp_path, str(comp), "--baseline", str(base), "--plots", str(tmp_path / "p"))
    assert doc["scenario"]["kind"] == "sweep"
    b, c = doc["baseline"]["summary"], doc["runs"][0]["summary"]
    assert b["resonance_peak_db"] > 10.0
    assert c["resonance_peak_db"] < 3.0
    # the bare actuator peaks at the mode the identification found
    wn = float(load_params(model_file)["shaper"]["wn"])
    assert b["resonance_frequency_hz"] == pytest.approx(wn / (2 * math.pi), rel=0.1)
    assert len(doc["baseline"]["harmonic"]["freqs_hz"]) >= 20
    assert "harmonic_response.png" in {Path(p).name for p in doc["plots"]}
