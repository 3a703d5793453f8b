"""n channels end to end over real DDS: the two-finger gripper example
(config/gripper_two_finger.yaml: two presets, a model file per channel, 100 samples per
message) through the node graph equals the offline chain, channel by channel.  The nodes
share one process (``single_process``: what this checks does not depend on the process
layout, test_graph.py runs both layouts; one process costs half the start-up of seven)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.graph.simulate import simulate_channels
from piezo_openloop.io import SIGNALS, load_run

pytestmark = pytest.mark.ros


def test_two_finger_gripper_graph_agrees_with_offline_per_channel(piezo_graph):
    overrides = {
        "reference_generator": {"pacing": "lockstep", "window": 1000},
        # the driver's watchdog is wall-clock: a stall of 1 s on a loaded machine would
        # ramp to the safe state mid-run; here it only guards the end of the run
        "actuator_driver": {"watchdog_timeout_s": 20.0},
    }
    graph = piezo_graph.run(
        "gripper_two_finger",
        "gripper_step",
        overrides,
        scenario_name="gripper_step",
        single_process=True,
    )
    run = graph.run
    assert run["plant_simulator"]["channel_presets"] == ["bimorph", "cantilever"]
    assert load_run(graph.bag).run_info["channel_names"] == ["left", "right"]
    offline = simulate_channels(run, t0_ns=graph.data(channel="left").t0_ns)
    for channel, want in zip(["left", "right"], offline, strict=True):
        got = graph.data(channel=channel)
        assert want.channel == channel and got.time.size == want.time.size == 4000
        np.testing.assert_array_equal(got.time, want.time)
        for name in SIGNALS:
            if name != "temperature":  # one per message, channel 0's
                np.testing.assert_allclose(
                    getattr(got, name),
                    getattr(want, name),
                    rtol=1e-12,
                    atol=1e-18,
                    err_msg=f"{channel}: {name}",
                )
    left, right = offline
    # two different actuators with their own models: different drives, both on target
    assert np.max(np.abs(left.drive_voltage - right.drive_voltage)) > 5.0
    for finger in offline:
        assert abs(finger.displacement[-1] - 20e-6) < 2e-6, finger.channel


def test_a_message_of_other_channels_is_an_error_naming_both():
    from piezo_openloop.nodes.blocks import SampleBlock, check_channels

    logged = []

    class Logger:
        def error(self, text, **kw):
            logged.append(text)

    class Node:
        def get_logger(self):
            return Logger()

    block = SampleBlock(np.array([1, 2]), ["left", "right"], {"effort": np.zeros((2, 2))})
    assert check_channels(Node(), block, "effort", ["left", "right"])
    assert not logged
    assert not check_channels(Node(), block, "effort", ["tip"])
    assert "['left', 'right']" in logged[0] and "['tip']" in logged[0]
    assert not check_channels(Node(), block, "position", ["left", "right"])  # no values
