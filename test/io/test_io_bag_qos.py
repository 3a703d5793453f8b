"""Issue 25 item 4: every topic of a bag carries ``offered_qos_profiles`` (rosbag2's
metadata), read back by rosbags and in metadata.yaml; the offline writer stores what the
graph's publishers offer; the adaptation rule is rosbag2's."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rosbags.interfaces import QosDurability, QosReliability
from test_io_bag_roundtrip import make_run

from piezo_openloop.io import BagRecorder, write_run_bag
from piezo_openloop.io.bag import joint_state_cdr, read_offered_qos, run_topics
from piezo_openloop.io.bag.qos import (
    GRAPH_OFFERS,
    adapt_to_offers,
    compatible,
    playback_profile,
    profile,
)
from piezo_openloop.signals import HISTORY_DEPTH, SIGNALS


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_offline_bag_says_what_the_graph_offers(tmp_path, storage):
    bag = tmp_path / "run"
    write_run_bag(bag, make_run(n=50), storage=storage)
    offers = read_offered_qos(bag)
    assert set(offers) == {f"/piezo/{s}" for s in SIGNALS} | {"/piezo/run_info"}
    for topic, profiles in offers.items():
        assert len(profiles) == 1, topic
        (q,) = profiles
        assert q.reliability == QosReliability.RELIABLE
        assert q.durability == QosDurability.TRANSIENT_LOCAL
        assert q.depth == (1 if topic.endswith("run_info") else HISTORY_DEPTH)
    # rosbag2's YAML form (format 9): policy names in lower case, durations sec/nsec
    meta = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
    entries = meta["rosbag2_bagfile_information"]["topics_with_message_count"]
    disp = next(e for e in entries if e["topic_metadata"]["name"] == "/piezo/displacement")
    profiles = disp["topic_metadata"]["offered_qos_profiles"]
    profiles = yaml.safe_load(profiles) if isinstance(profiles, str) else profiles
    assert profiles[0]["reliability"] == "reliable"
    assert profiles[0]["durability"] == "transient_local"
    assert profiles[0]["depth"] == HISTORY_DEPTH
    assert profiles[0]["deadline"] == {"sec": 2147483647, "nsec": 4294967295}


def test_graph_offers_are_the_nodes_profiles():
    """The offline writer's offers are what nodes/common.py's publishers offer (if the
    chain's QoS changes there, GRAPH_OFFERS in io/bag/qos.py changes with it)."""
    from piezo_openloop.nodes.bag_qos import offer_of
    from piezo_openloop.nodes.common import EVENT_QOS, SAMPLE_QOS

    for kind, rclpy_profile in (("sample", SAMPLE_QOS), ("event", EVENT_QOS)):
        ours, theirs = GRAPH_OFFERS[kind], offer_of(rclpy_profile)
        assert (ours.reliability, ours.durability, ours.history, ours.depth) == (
            theirs.reliability,
            theirs.durability,
            theirs.history,
            theirs.depth,
        ), kind


def test_recorder_connects_topics_with_their_offers(tmp_path):
    """Deferred: a topic is registered with the offers given to connect(); one never
    connected is still declared at close, with no offer."""
    best_effort = profile(False, False, 10)
    topics = run_topics()
    rec = BagRecorder(tmp_path / "bag", topics=topics, deferred=True).open()
    rec.connect("/piezo/displacement", [best_effort])
    rec.write_raw("/piezo/displacement", joint_state_cdr(1000, ["tip"], position=[1e-6]), 1)
    rec.write_raw("/piezo/reference", joint_state_cdr(1000, ["tip"], position=[2e-6]), 2)
    rec.close()
    offers = read_offered_qos(tmp_path / "bag")
    assert offers["/piezo/displacement"] == [best_effort]
    assert offers["/piezo/reference"] == []  # written without connect(): nothing known
    assert offers["/piezo/temperature"] == []  # never published: declared, no offer
    assert set(offers) == set(topics)
    assert rec.message_counts["/piezo/displacement"] == 1


def test_adaptation_is_rosbag2s():
    reliable_latched = profile(True, True, 100)
    reliable_volatile = profile(True, False, 100)
    best_effort = profile(False, False, 5)
    assert adapt_to_offers([reliable_latched]) == (True, True)
    assert adapt_to_offers([reliable_latched, reliable_volatile]) == (True, False)
    assert adapt_to_offers([reliable_latched, best_effort]) == (False, False)
    assert adapt_to_offers([]) == (False, False)
    assert compatible(best_effort, False, False)
    assert not compatible(best_effort, True, False)
    assert not compatible(reliable_volatile, True, True)
    assert compatible(reliable_latched, True, True)
    # playback: the recorded offer if the publishers agreed, else one all could take
    assert playback_profile([reliable_latched], "/piezo/reference") == reliable_latched
    mixed = playback_profile([reliable_latched, best_effort], "/piezo/reference")
    assert (mixed.reliability, mixed.durability) == (
        QosReliability.BEST_EFFORT,
        QosDurability.VOLATILE,
    )
    assert np.isclose(mixed.depth, 100)
    assert playback_profile([], "/piezo/driver_event") == GRAPH_OFFERS["event"]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_reindex_keeps_the_offers(tmp_path, storage):
    """A bag whose metadata.yaml is gone (a killed recorder's): reindex rebuilds it with
    the offers its storage file holds (mcap channel metadata, sqlite3 topics table)."""
    from piezo_openloop.io.reindex import reindex_bag

    best_effort = profile(False, False, 10)
    bag = tmp_path / "bag"
    rec = BagRecorder(bag, storage=storage, topics=run_topics(), deferred=True).open()
    rec.connect("/piezo/displacement", [best_effort])
    rec.write_raw("/piezo/displacement", joint_state_cdr(1000, ["tip"], position=[1e-6]), 1)
    rec.close()
    (bag / "metadata.yaml").unlink()
    reindex_bag(bag)
    offers = read_offered_qos(bag)
    assert offers["/piezo/displacement"] == [best_effort]
    assert offers["/piezo/run_info"] == [GRAPH_OFFERS["run_info"]]
