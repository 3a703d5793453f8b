"""Blocks of samples per message (io/blocks.py): JointTrajectory CDR written with numpy
is rosbags' own serialisation, decodes back exactly, and every bag reader unpacks it."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.errors import RunDataError
from piezo_openloop.io import RunData, load_run, read_topic_series, write_run_bag
from piezo_openloop.io.blocks import decode_block, encode_block, split_blocks
from piezo_openloop.io.runinfo import typestore

MSGTYPE = "trajectory_msgs/msg/JointTrajectory"


def _stamps(b: int, t0: int = 5 * 10**9 + 7, fs: float = 3000.0) -> np.ndarray:
    # a non-integer period in ns (floor(k * 1e9 / fs)) and a block across a second
    return t0 + np.floor(np.arange(b) * 1e9 / fs).astype(np.int64)


@pytest.mark.parametrize("b, names", [(1, ["tip"]), (7, ["left", "right"]), (100, ["a"])])
def test_encoded_block_is_rosbags_message_with_exact_stamps(b, names):
    rng = np.random.default_rng(b)
    stamps = _stamps(b, t0=2 * 10**9 - 1000)
    pos = rng.normal(size=(b, len(names)))
    raw = encode_block(stamps, names, {"position": pos})
    msg = typestore().deserialize_cdr(raw, MSGTYPE)
    assert list(msg.joint_names) == names
    t0 = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    got = [t0 + p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points]
    np.testing.assert_array_equal(got, stamps)
    np.testing.assert_array_equal(np.vstack([p.positions for p in msg.points]), pos)
    assert all(len(p.effort) == len(p.velocities) == 0 for p in msg.points)
    s, n, values = decode_block(raw)
    np.testing.assert_array_equal(s, stamps)
    assert n == names and set(values) == {"position"}
    np.testing.assert_array_equal(values["position"], pos)


def test_rosbags_messages_of_other_shapes_decode_too():
    """A block written by another tool (rosbags: ragged points, big endian) decodes."""
    store = typestore()
    types = store.types
    dur = types["builtin_interfaces/msg/Duration"]
    point = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    pts = [
        point(
            positions=np.array([1.0, 2.0]),
            velocities=np.array([0.5, 0.25]) if k else np.zeros(0),
            accelerations=np.zeros(0),
            effort=np.zeros(0),
            time_from_start=dur(sec=k, nanosec=10 * k),
        )
        for k in range(3)
    ]
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=3, nanosec=4), frame_id="lab"
    )
    msg = types[MSGTYPE](header=header, joint_names=["l", "r"], points=pts)
    for little in (True, False):
        raw = bytes(store.serialize_cdr(msg, MSGTYPE, little_endian=little))
        stamps, names, values = decode_block(raw)
        np.testing.assert_array_equal(stamps, [3 * 10**9 + 4 + k * (10**9 + 10) for k in range(3)])
        assert names == ["l", "r"] and set(values) == {"position"}
        np.testing.assert_array_equal(values["position"], [[1.0, 2.0]] * 3)
    with pytest.raises(RunDataError, match="cannot decode"):
        decode_block(raw[:20])


def test_split_blocks_covers_every_sample_once():
    assert split_blocks(25, 10) == [(0, 10), (10, 20), (20, 25)]
    assert split_blocks(3, 1) == [(0, 1), (1, 2), (2, 3)]


@pytest.fixture(scope="module")
def run() -> RunData:
    n = 257  # not a multiple of the block sizes
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(1)
    return RunData(
        time=t,
        reference=np.sin(t),
        voltage_command=40 * np.sin(t),
        drive_voltage=40 * np.sin(t) + 1,
        displacement=rng.normal(size=n) * 1e-6,
        temperature=22 + t,
        channel="tip",
        sample_rate_hz=1000.0,
        t0_ns=10**9,
    )


@pytest.mark.parametrize("b", [10, 100])
def test_bag_readers_unpack_the_block_form(tmp_path, run, b):
    per_sample = load_run(_bag(tmp_path / "one", run, 1))
    blocks_bag = _bag(tmp_path / "blocks", run, b)
    blocks = load_run(blocks_bag)
    np.testing.assert_array_equal(blocks.time, per_sample.time)
    for name in ("reference", "voltage_command", "drive_voltage", "displacement"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(per_sample, name))
    # one temperature per message, at its first sample, held over the message
    first = np.repeat(np.arange(0, run.time.size, b), b)[: run.time.size]
    np.testing.assert_array_equal(blocks.temperature, run.temperature[first])
    assert blocks.missing_samples == {}
    stamps, values = read_topic_series(blocks_bag, "/piezo/drive_voltage")
    np.testing.assert_array_equal(stamps, run.stamp_ns)
    np.testing.assert_array_equal(values, run.drive_voltage)
    with pytest.raises(RunDataError, match="channel 'left' not in joint_names"):
        load_run(blocks_bag, channel="left")


def _bag(path, run, b):
    write_run_bag(path, run, samples_per_message=b)
    return path


@pytest.mark.parametrize("fields", [("position",), ("effort",), ("position", "velocity")])
@pytest.mark.parametrize("n_points", [1, 2, 3, 10, 101])
@pytest.mark.parametrize("names", [("tip",), ("a", "b", "c")])
def test_every_layout_round_trips_and_matches_rosbags(fields, n_points, names):
    """Periodic (strided) and gathered layouts alike: encode -> rosbags decode and
    decode_block give back the stamps and values exactly."""
    from piezo_openloop.io.cdr import deserialize_cdr

    rng = np.random.default_rng(n_points)
    stamps = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(1, 10**9, n_points))
    values = {f: rng.normal(size=(n_points, len(names))) for f in fields}
    raw = encode_block(stamps, names, values)
    got_stamps, got_names, got = decode_block(raw)
    assert np.array_equal(got_stamps, stamps) and got_names == list(names)
    assert set(got) == set(fields)
    for f in fields:
        assert np.array_equal(got[f], values[f])
    msg = deserialize_cdr(raw, "trajectory_msgs/msg/JointTrajectory")
    first = {"position": "positions", "velocity": "velocities", "effort": "effort"}
    for f in fields:
        assert np.array_equal(np.vstack([getattr(p, first[f]) for p in msg.points]), values[f])
