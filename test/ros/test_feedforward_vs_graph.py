"""`piezo-openloop feedforward` gives the same drive voltages as the node graph for the
same model and reference (the lab plays them through its own DAQ)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main as cli
from piezo_openloop.io import load_run, read_drive_csv, write_reference_csv
from piezo_openloop.params.resources import config_dir

pytestmark = pytest.mark.ros


def test_feedforward_equals_the_graph_drive(tmp_path, staircase_graph):
    """The default configuration's staircase through the graph (conftest.staircase_graph)."""
    model = config_dir() / "models" / "bimorph.yaml"
    run, result = staircase_graph
    assert run["hysteresis_inverse"]["model_file"].endswith("/config/models/bimorph.yaml")
    graph = load_run(result.bag).drop_missing(("reference",))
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
                "--default-limits",
            ]
        )
        == 0
    )
    drive = read_drive_csv(drive_csv)
    np.testing.assert_allclose(drive.voltage, graph.drive_voltage, rtol=1e-12, atol=1e-12)
    assert np.ptp(drive.voltage) > 10.0
