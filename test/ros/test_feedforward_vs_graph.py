"""`piezo-openloop feedforward` gives the same drive voltages as the node graph for the
same model and reference (the lab plays them through its own DAQ)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main as cli
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.io import load_run, read_drive_csv, write_reference_csv
from piezo_openloop.params.resources import config_dir

pytestmark = pytest.mark.ros


def test_feedforward_equals_the_graph_drive(tmp_path, ros_env):
    model = config_dir() / "models" / "bimorph.yaml"
    run = resolve_run("default", "staircase", {"reference_generator": {"pacing": "lockstep"}})
    graph = load_run(run_graph(run, tmp_path / "bag").bag).drop_missing(("reference",))
    ref_csv, drive_csv = tmp_path / "ref.csv", tmp_path / "drive.csv"
    write_reference_csv(ref_csv, graph.time, graph.reference, sample_rate_hz=1000.0)
    assert (
        cli(
            [
                "feedforward",
                "--model",
                str(model),
                "--reference",
                str(ref_csv),
                "--out",
                str(drive_csv),
            ]
        )
        == 0
    )
    drive = read_drive_csv(drive_csv)
    np.testing.assert_allclose(drive.voltage, graph.drive_voltage, rtol=1e-12, atol=1e-12)
    assert np.ptp(drive.voltage) > 10.0
