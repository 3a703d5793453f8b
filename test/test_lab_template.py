"""config/lab_template.yaml (issue 24 item 4): the project's loader reads it, it names
every field the schema says a lab sets (params/schema.py: LAB_PARAMETERS), each with its
comment, and the lab commands take it as it is (plan, feedforward, a dry run's blocks)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.graph.preflight import check_run
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.io import read_drive_csv, write_reference_csv
from piezo_openloop.params.files import flatten, load_params, parse_sections
from piezo_openloop.params.resources import config_dir
from piezo_openloop.params.schema import LAB_PARAMETERS
from piezo_openloop.registry import NODES

TEMPLATE = config_dir() / "lab_template.yaml"


def test_lab_parameters_are_parameters_of_their_nodes():
    for node, names in LAB_PARAMETERS.items():
        nodes = [n for n in NODES.values()] if node == "*" else [NODES[node]]
        for info in nodes:
            declared = {spec.name for spec in info.params}
            assert set(names) <= declared, (info.name, set(names) - declared)


@pytest.mark.parametrize("node", sorted(LAB_PARAMETERS))
def test_the_template_names_every_lab_parameter(node):
    """Each one set explicitly in the template, in its node's section (the shared ones in
    the /** section), on a line of its own with a comment."""
    if node == "*":
        given = flatten(parse_sections(TEMPLATE.read_text(encoding="utf-8"))["/**"])
    else:
        given = flatten(load_params(TEMPLATE, node))
    missing = [name for name in LAB_PARAMETERS[node] if name not in given]
    assert not missing, f"{TEMPLATE.name} does not set {missing} for {node}"
    text = TEMPLATE.read_text(encoding="utf-8")
    for name in LAB_PARAMETERS[node]:
        leaf = name.rsplit(".", 1)[-1]
        assert re.search(rf"^\s+{leaf}: .*# LAB", text, flags=re.M), f"{leaf}: no LAB comment"


def test_the_template_is_a_valid_run_configuration():
    """Every section applies to a node of the open-loop graph, every value passes the
    schema, and every block builds (the stages bypassed until a model is identified)."""
    run = resolve_run(TEMPLATE, "default")
    check_run(run)
    driver = run["actuator_driver"]
    assert driver["limits.v_max"] == 10.0 and driver["soft_start_s"] == 0.1
    assert run["recorder"]["input_qos"] == run["reference_generator"]["input_qos"] == "reliable"
    assert not any(run[s]["enabled"] for s in ("input_shaper", "creep_compensator"))


def test_plan_and_feedforward_take_the_template(tmp_path, capsys):
    assert main(["plan", "--config", str(TEMPLATE), "--out", str(tmp_path / "plan")]) == 0
    out = capsys.readouterr().out
    assert "hysteresis.csv: hysteresis" in out and "0 .. 10 V" in out
    t = np.arange(0, 1.0, 1e-3)
    ref = tmp_path / "ref.csv"
    write_reference_csv(ref, t, 4e-6 * (1 - np.cos(2 * np.pi * t)) / 2, sample_rate_hz=1000.0)
    model = str(config_dir() / "models" / "bimorph.yaml")
    args = ["feedforward", "--model", model, "--reference", str(ref), "--config", str(TEMPLATE)]
    assert main([*args, "--out", str(tmp_path / "drive.csv")]) == 0
    assert "not at rest" not in capsys.readouterr().err
    v = read_drive_csv(tmp_path / "drive.csv").voltage
    assert v.size == 1000 and 0.0 <= v.min() and v.max() <= 10.0


def test_a_planned_drive_plays_through_the_template_as_written(tmp_path, capsys):
    """docs/interfaces.md "The DAQ path": a drive CSV as a csv scenario (column voltage,
    scale = the template's static gain) with the stages bypassed reaches the actuator as
    the CSV's voltage (it starts at rest: the soft start leaves it alone)."""
    from piezo_openloop.io import load_run
    from piezo_openloop.io.lab_csv import read_csv_table

    assert main(["plan", "--config", str(TEMPLATE), "--out", str(tmp_path / "plan")]) == 0
    drive = tmp_path / "plan" / "step_train.csv"
    gain = load_params(TEMPLATE, "hysteresis_inverse")["static_gain_m_per_v"]
    scenario = tmp_path / "play.yaml"
    scenario.write_text(
        "/**/reference_generator:\n  ros__parameters:\n    scenario:\n      type: csv\n"
        f"      file: {drive}\n      column: voltage\n      scale: {gain!r}\n",
        encoding="utf-8",
    )
    sim = ["simulate", "--config", str(TEMPLATE), "--scenario", str(scenario)]
    assert main([*sim, "--out", str(tmp_path / "run.csv")]) == 0
    planned = read_csv_table(drive, ("time", "voltage"))[0]["voltage"]
    played = load_run(tmp_path / "run.csv").voltage
    assert played.size == planned.size and np.ptp(planned) > 5.0
    np.testing.assert_allclose(played, planned, rtol=0, atol=1e-12)
