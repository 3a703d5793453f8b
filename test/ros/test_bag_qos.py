"""Issue 25 item 4, rosbag2 parity: the recorder adapts each subscription to what the
topic's publishers offer (no ``input_qos`` set), reports a later publisher it cannot take,
writes each topic's offers into the bag, and a recorded topic played back with its
recorded QoS feeds the stages (their default ``input_qos: lossless``).  The package's
nodes are real processes; the publishers and the player run in the test process."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rosbags.interfaces import QosDurability, QosReliability
from test_external_qos import PERIOD_NS, T0, node_cmd, publish_samples, qos_profile

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.io import load_run
from piezo_openloop.io.bag import read_offered_qos

pytestmark = pytest.mark.ros


def _record(probe_node, ros_env, tmp_path, ns, publishers, values, later=None):
    """A recorder with no input_qos in ``ns``; ``publishers`` {signal: QoS kind} publish
    ``values`` once the recorder matched them all; ``later`` (signal, kind): a second
    publisher made afterwards.  Returns (bag, recorder log text)."""
    from sensor_msgs.msg import JointState

    bag, log = tmp_path / "bag", tmp_path / "recorder.log"
    proc = start_process(node_cmd("recorder", ns, f"bag_path:={bag}"), ros_env, log)
    pubs = {
        s: probe_node.create_publisher(JointState, f"{ns}/{s}", qos_profile(kind))
        for s, kind in publishers.items()
    }
    extra = None
    try:
        matched = lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())  # noqa: E731
        assert wait_until(matched, 90.0), log.read_text(errors="replace")
        time.sleep(0.5)
        for s, pub in pubs.items():
            publish_samples(
                probe_node, pub, "effort" if s.endswith("voltage") else "position", values
            )
        if later is not None:
            signal, kind = later
            extra = probe_node.create_publisher(JointState, f"{ns}/{signal}", qos_profile(kind))
            reported = lambda: "NOT recorded" in log.read_text(errors="replace")  # noqa: E731
            assert wait_until(reported, 90.0), log.read_text(errors="replace")
        time.sleep(1.0)
    finally:
        status = stop_process(proc)
        for pub in [*pubs.values(), *([extra] if extra is not None else [])]:
            probe_node.destroy_publisher(pub)
    text = log.read_text(errors="replace")
    assert status in (0, -2), text
    return bag, text


def test_sensor_data_displacement_is_recorded_without_input_qos(probe_node, ros_env, tmp_path):
    """A lab's sensor driver with the sensor-data QoS (BEST_EFFORT): recorded with the
    recorder's defaults, and its offer is in the bag."""
    values = np.linspace(0.0, 3e-5, 200)
    bag, _ = _record(
        probe_node, ros_env, tmp_path, "/adapt_be", {"displacement": "sensor_data"}, values
    )
    run = load_run(bag)
    received = np.isfinite(run.displacement)
    # best effort on loopback at 500 samples/s: a loss is possible, not likely
    assert received.sum() >= 180
    stamps = run.t0_ns + np.round(run.time * 1e9).astype(np.int64)
    k = (stamps[received] - T0) // PERIOD_NS
    np.testing.assert_array_equal(run.displacement[received], values[k])
    (offer,) = read_offered_qos(bag)["/adapt_be/displacement"]
    assert offer.reliability == QosReliability.BEST_EFFORT
    assert offer.durability == QosDurability.VOLATILE


def test_a_later_incompatible_publisher_is_reported_once(probe_node, ros_env, tmp_path):
    """The first publisher offers RELIABLE (the default QoS): recorded losslessly; one
    that comes later with BEST_EFFORT cannot reach that subscription: one WARN line
    naming the topic and the publisher's node."""
    values = np.linspace(0.0, 2e-5, 50)
    bag, text = _record(
        probe_node,
        ros_env,
        tmp_path,
        "/adapt_late",
        {"displacement": "default"},
        values,
        later=("displacement", "sensor_data"),
    )
    warnings = [line for line in text.splitlines() if "NOT recorded" in line]
    assert len(warnings) == 1, text
    assert "/adapt_late/displacement" in warnings[0] and "/test/test_probe" in warnings[0]
    assert "WARN" in warnings[0]
    run = load_run(bag)
    np.testing.assert_array_equal(run.displacement, values)  # reliable: every sample
    (offer,) = read_offered_qos(bag)["/adapt_late/displacement"]
    assert (offer.reliability, offer.durability) == (
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
    )


def test_recorded_reference_played_back_feeds_the_stages(probe_node, ros_env, tmp_path):
    """A reference recorded from a publisher with the package's QoS (as the generator
    publishes it), played back by our player with its recorded QoS into an input_shaper
    with its defaults (input_qos lossless): the shaper takes every sample and shapes it
    as the offline block does."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from piezo_openloop.graph.chain import build_input_shaper
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.nodes.common import SAMPLE_QOS
    from piezo_openloop.nodes.player import TopicPlayer
    from piezo_openloop.params.resources import config_dir

    n = 120
    values = np.concatenate([np.zeros(20), np.full(n - 20, 2e-5)])
    rec_dir = tmp_path / "rec"
    rec_dir.mkdir()
    # record: a publisher with the package's own QoS, as reference_generator's
    bag, log = rec_dir / "bag", rec_dir / "recorder.log"
    proc = start_process(node_cmd("recorder", "/played", f"bag_path:={bag}"), ros_env, log)
    pub = probe_node.create_publisher(JointState, "/played/reference", SAMPLE_QOS)
    try:
        assert wait_until(lambda: pub.get_subscription_count() >= 1, 90.0), log.read_text()
        publish_samples(probe_node, pub, "position", values)
    finally:
        stop_process(proc)
        probe_node.destroy_publisher(pub)
    (offer,) = read_offered_qos(bag)["/played/reference"]
    assert (offer.reliability, offer.durability) == (
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
    )
    # play it into an input_shaper (defaults: lossless) in another namespace
    config = config_dir() / "default.yaml"
    shaped: dict[int, float] = {}

    def on_shaped(msg) -> None:
        shaped[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg.position[0]

    sub = probe_node.create_subscription(
        JointState, "/replayed/shaped_reference", on_shaped, QoSProfile(depth=1000)
    )
    shaper = start_process(
        node_cmd("input_shaper", "/replayed", files=(config,)), ros_env, tmp_path / "shaper.log"
    )
    executor = SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    player = None
    try:
        player = TopicPlayer(probe_node, bag, "/played/reference", "/replayed/reference")
        assert player.qos.durability.name == "TRANSIENT_LOCAL"
        assert wait_until(lambda: player.pub.get_subscription_count() >= 1, 90.0)
        assert player.play() == n
        deadline = time.monotonic() + 90.0  # a hang guard, not a figure
        while len(shaped) < n and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        stop_process(shaper)
        executor.remove_node(probe_node)
        probe_node.destroy_subscription(sub)
        if player is not None:
            probe_node.destroy_publisher(player.pub)
    assert "incompatible QoS" not in (tmp_path / "shaper.log").read_text(errors="replace")
    assert sorted(shaped) == [T0 + k * PERIOD_NS for k in range(n)]
    params = resolve_run(config, None)["input_shaper"]
    offline = build_input_shaper(params).process(values)
    got = np.array([shaped[T0 + k * PERIOD_NS] for k in range(n)])
    np.testing.assert_allclose(got, offline, rtol=1e-12, atol=1e-18)
    assert not np.allclose(got, values)  # shaped, not passed through


def test_the_qos_hint_never_names_the_value_already_set():
    """Issue 25, what fails 7: a best-effort publisher against input_qos 'reliable' was
    told to set 'reliable'."""
    from piezo_openloop.nodes.common import input_qos_hint

    hint = input_qos_hint("reliable", "RELIABILITY")
    assert "to 'sensor_data'" in hint and "'reliable' for" not in hint
    hint = input_qos_hint("lossless", "DURABILITY")
    assert "'reliable'" in hint and "'sensor_data'" in hint and "to 'lossless'" not in hint
    assert "'adapt'" in input_qos_hint("lossless", "RELIABILITY", recorder=True)
    assert "'adapt'" not in input_qos_hint("lossless", "RELIABILITY")
