"""n channels offline: per-channel model files and presets, and the errors that name
both sides of a channel mismatch."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.errors import ParamsError
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_channels
from piezo_openloop.io import load_run, write_run_bag

SHORT = {"reference_generator": {"scenario": {"duration_s": 0.05}}}


def test_simulate_writes_every_channel_with_its_own_model_and_plant(tmp_path):
    run = resolve_run("gripper_two_finger", "gripper_step", SHORT)
    left, right = simulate_channels(run)
    assert (left.channel, right.channel) == ("left", "right")
    np.testing.assert_array_equal(left.reference, right.reference)
    assert not np.allclose(left.voltage_command, right.voltage_command)
    for b in (1, 100):
        bag = tmp_path / f"b{b}"
        write_run_bag(bag, [left, right], samples_per_message=b)
        for want in (left, right):
            got = load_run(bag, want.channel)
            np.testing.assert_array_equal(got.displacement, want.displacement)
            np.testing.assert_array_equal(got.voltage_command, want.voltage_command)
        assert load_run(bag).run_info["channel_names"] == ["left", "right"]


def test_a_model_file_list_of_another_length_names_both():
    bad = {"input_shaper": {"channel_model_files": ["a.yaml", "b.yaml", "c.yaml"]}, **SHORT}
    run = resolve_run("gripper_two_finger", "gripper_step", bad)
    with pytest.raises(ParamsError, match=r"3 entries .* for the 2 channels \['left', 'right'\]"):
        simulate_channels(run)


def test_nodes_with_other_channels_are_refused_naming_both():
    with pytest.raises(ParamsError, match=r"'channels': plant_simulator has \['a'\] but"):
        resolve_run("default", "default", {"plant_simulator": {"channels": ["a"]}})
    with pytest.raises(ParamsError, match="samples_per_message"):
        resolve_run("default", "default", {"recorder": {"samples_per_message": 7}})
