"""Issue 25 item 4: ``piezo-openloop replay BAG`` plays the recorded reference (or drive)
through the chain again and compares with the recording sample for sample.  Offline here,
on bags from ``simulate``; the graph's own bag and ``--graph`` are in
test/ros/test_replay_graph.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezo_openloop.cli.main import main as cli
from piezo_openloop.graph import replay
from piezo_openloop.io import RunData, load_run, write_run_bag

SIGNALS = (
    "shaped_reference",
    "creep_compensated_reference",
    "voltage_command",
    "drive_voltage",
    "displacement",
)


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    """The default configuration's 2 s scenario, simulated offline to a bag."""
    bag = tmp_path_factory.mktemp("replay") / "sim"
    assert cli(["simulate", "--out", str(bag)]) == 0
    return bag


def _replay(tmp_path, capsys, *args: str) -> tuple[dict, str]:
    out = tmp_path / f"replay_{len(list(tmp_path.iterdir()))}.json"
    assert cli(["replay", *args, "--json", str(out)]) == 0
    return json.loads(out.read_text(encoding="utf-8")), capsys.readouterr().out


def test_unchanged_bag_with_its_model_agrees_to_numerical_precision(sim_bag, tmp_path, capsys):
    doc, table = _replay(tmp_path, capsys, str(sim_bag))
    recorded = load_run(sim_bag)
    assert doc["from"] == "reference" and doc["mode"] == "offline"
    assert doc["samples"] == recorded.time.size == 2000
    assert set(doc["signals"]) == set(SIGNALS)
    for name, figures in doc["signals"].items():
        scale = float(np.nanmax(np.abs(getattr(recorded, name))))
        assert figures["compared"] == 2000, name
        assert figures["max_abs"] <= 1e-12 * scale, (name, figures)
        assert figures["rms"] <= figures["max_abs"]
        assert name in table  # one table on stdout, a line per signal


def test_another_model_moves_the_figure(sim_bag, tmp_path, capsys):
    doc, _ = _replay(tmp_path, capsys, str(sim_bag), "--model", "bimorph_shaped_pi")
    assert doc["model"] == "bimorph_shaped_pi"
    # another hysteresis model: a different drive by about 0.1 V, and a different response
    assert doc["signals"]["drive_voltage"]["max_abs"] > 1e-2
    assert doc["signals"]["displacement"]["max_abs"] > 1e-8


def test_from_drive_replays_the_plant(sim_bag, tmp_path, capsys):
    doc, _ = _replay(tmp_path, capsys, str(sim_bag), "--from", "drive")
    assert set(doc["signals"]) == {"displacement"}
    scale = float(np.nanmax(np.abs(load_run(sim_bag).displacement)))
    assert doc["signals"]["displacement"]["max_abs"] <= 1e-12 * scale


def test_a_changed_sample_is_found_where_it_is(sim_bag, tmp_path):
    """A drive sample altered in the recording: the difference is there and nowhere else
    on that signal (sample for sample, not a fit)."""
    recorded = replay.trimmed(load_run(sim_bag))
    run = replay.recorded_run(recorded)
    changed = recorded.select(slice(None))
    changed.drive_voltage = recorded.drive_voltage.copy()
    changed.drive_voltage[700] += 0.25
    out = replay.compare(changed, replay.replay_offline(changed, run), SIGNALS)
    by_name = {d.signal: d for d in out}
    assert by_name["drive_voltage"].max_abs == pytest.approx(0.25, rel=1e-9)
    assert by_name["drive_voltage"].rms == pytest.approx(0.25 / np.sqrt(2000), rel=1e-9)
    assert by_name["voltage_command"].max_abs == 0.0


def test_a_bag_without_its_configuration_is_one_line(tmp_path, capsys):
    t = np.arange(100) / 1000.0
    run = RunData(time=t, reference=1e-6 * t, drive_voltage=t, displacement=1e-6 * t)
    write_run_bag(tmp_path / "bare", run)
    assert cli(["replay", str(tmp_path / "bare")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "config_yaml" in err, err
