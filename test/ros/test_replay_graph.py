"""Issue 25 item 4: ``replay`` on the node graph's own bag (the recorder's, its QoS
discovered from the real nodes) and ``replay --graph`` (the recorded reference through
the node graph again): both agree with the recording to numerical precision."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rosbags.interfaces import QosDurability, QosReliability

from piezo_openloop.cli.main import main as cli
from piezo_openloop.io import load_run
from piezo_openloop.io.bag import read_offered_qos
from piezo_openloop.signals import SIGNALS

pytestmark = pytest.mark.ros

CHAIN = ("shaped_reference", "creep_compensated_reference", "voltage_command", "drive_voltage")


def _figures(tmp_path, *args: str) -> dict:
    out = tmp_path / "replay.json"
    assert cli(["replay", *args, "--json", str(out)]) == 0
    return json.loads(out.read_text(encoding="utf-8"))


def _assert_agrees(doc: dict, recorded, n: int) -> None:
    assert doc["samples"] == n
    for name in (*CHAIN, "displacement"):
        figures = doc["signals"][name]
        scale = float(np.nanmax(np.abs(getattr(recorded, name))))
        assert figures["compared"] == n, (name, figures)
        assert figures["max_abs"] <= 1e-12 * scale, (name, figures)


def test_graph_bag_replays_offline_to_numerical_precision(staircase_graph, tmp_path):
    _, result = staircase_graph
    offers = read_offered_qos(result.bag)
    for signal in (s for s in SIGNALS if s != "temperature"):
        (offer,) = offers[f"/piezo/{signal}"]  # one publisher each, as discovered
        assert offer.reliability == QosReliability.RELIABLE, signal
        assert offer.durability == QosDurability.TRANSIENT_LOCAL, signal
    recorded = load_run(result.bag).drop_missing(("reference",))
    doc = _figures(tmp_path, str(result.bag))
    _assert_agrees(doc, recorded, recorded.time.size)
    moved = _figures(tmp_path, str(result.bag), "--model", "bimorph_shaped_pi")
    assert moved["signals"]["drive_voltage"]["max_abs"] > 1e-2


def test_replay_through_the_graph_agrees_with_the_simulated_bag(tmp_path, ros_env, capsys):
    sim = tmp_path / "sim"
    assert cli(["simulate", "--out", str(sim), "--set", "reference_generator:pacing=lockstep"]) == 0
    doc = _figures(tmp_path, str(sim), "--graph", "--out", str(tmp_path / "replayed"))
    assert doc["mode"] == "graph"
    replayed = load_run(tmp_path / "replayed" / "bag")  # the generator played the CSV
    assert "type: csv" in replayed.run_info["config_yaml"]
    assert "reference.csv" in replayed.run_info["config_yaml"]
    recorded = load_run(sim)
    _assert_agrees(doc, recorded, recorded.time.size)
    assert "replay of" in capsys.readouterr().out
