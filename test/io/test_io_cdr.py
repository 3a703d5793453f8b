"""Vectorised CDR coding equals rosbags message by message; fallbacks for odd topics."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.io import RunDataError
from piezo_openloop.io.cdr import (
    decode_joint_states,
    decode_temperatures,
    deserialize_cdr,
    encode_joint_states,
    encode_temperatures,
    joint_state_cdr,
    joint_state_layout,
    temperature_cdr,
)
from piezo_openloop.io.runinfo import typestore

T0 = 1_700_000_000_000_000_000


@pytest.mark.parametrize("names", [["a"], ["left", "right"], ["axis_with_a_long_name_x7"]])
@pytest.mark.parametrize("field", ["position", "velocity", "effort"])
def test_encode_equals_rosbags_per_message(names, field):
    rng = np.random.default_rng(1)
    stamps = T0 + np.arange(40, dtype=np.int64) * 100_000 + rng.integers(0, 99, 40)
    values = rng.normal(0, 1, (40, len(names)))
    values[3, 0] = np.nan
    rows = encode_joint_states(stamps, names, field, values)
    for k in range(40):
        assert rows[k].tobytes() == joint_state_cdr(stamps[k], names, **{field: values[k]})
    got_stamps, got, channel = decode_joint_states([r.tobytes() for r in rows], field, names[-1])
    assert channel == names[-1]
    assert np.array_equal(got_stamps, stamps)
    assert got.tobytes() == values[:, -1].tobytes()


def test_temperature_encode_decode_equals_rosbags():
    stamps = np.arange(30, dtype=np.int64) * 1_000_000
    temps = 20 + np.arange(30) / 7
    rows = encode_temperatures(stamps, temps, frame_id="rig")
    for k in range(30):
        assert rows[k].tobytes() == temperature_cdr(stamps[k], temps[k], frame_id="rig")
    s, v = decode_temperatures([r.tobytes() for r in rows])
    assert np.array_equal(s, stamps) and v.tobytes() == temps.tobytes()


def test_layout_size_matches_rosbags():
    for names, counts in ((["a"], (1, 0, 0)), (["ab", "cde"], (2, 2, 0)), ([], (0, 0, 0))):
        data = joint_state_cdr(0, names, *(np.zeros(c) for c in counts))
        assert joint_state_layout(names, counts).size == len(data)


def test_decode_falls_back_when_names_change_within_a_topic():
    raws = [
        joint_state_cdr(1, ["a", "b"], position=[1.0, 2.0]),
        joint_state_cdr(2, ["b", "a"], position=[3.0, 4.0]),
        joint_state_cdr(3, ["a"], position=[5.0]),
    ]
    stamps, values, _ = decode_joint_states(raws, "position", "a")
    assert stamps.tolist() == [1, 2, 3] and values.tolist() == [1.0, 4.0, 5.0]
    with pytest.raises(RunDataError, match="channel 'b' not in names"):
        decode_joint_states(raws, "position", "b", where="bag: topic")


def test_decode_tolerates_trailing_bytes_and_big_endian():
    data = joint_state_cdr(5, ["a"], effort=[1.25])
    padded = [data + bytes(8), data + bytes(8)]  # as rclpy's serialize_message returns
    assert decode_joint_states(padded, "effort", None)[1].tolist() == [1.25, 1.25]
    msg = deserialize_cdr(padded[0], "sensor_msgs/msg/JointState")
    big = bytes(typestore().serialize_cdr(msg, "sensor_msgs/msg/JointState", little_endian=False))
    stamps, values, channel = decode_joint_states([big], "effort", None)
    assert (stamps.tolist(), values.tolist(), channel) == ([5], [1.25], "a")


def test_decode_errors():
    with pytest.raises(RunDataError, match="cannot decode"):
        decode_joint_states([b"\x00\x01\x00\x00\x01"], "position", None, where="x")
    with pytest.raises(RunDataError, match="empty name list"):
        decode_joint_states([joint_state_cdr(0, [])], "position", None)
    with pytest.raises(ValueError, match="stamps_ns"):
        encode_joint_states(np.array([-1]), ["a"], "position", np.array([1.0]))
    with pytest.raises(ValueError, match="field"):
        decode_joint_states([joint_state_cdr(0, ["a"])], "name", None)
    with pytest.raises(ValueError, match="field_name"):
        encode_joint_states(np.array([1]), ["a"], "name", np.array([1.0]))
