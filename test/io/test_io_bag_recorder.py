"""BagRecorder: raw CDR bytes in, aligned RunData out (no rclpy needed)."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from piezo_openloop.io import BagRecorder, RunDataError, load_run, read_topic_series
from piezo_openloop.io.bag import joint_state_cdr, run_topics, temperature_cdr
from piezo_openloop.io.runinfo import typestore

NS = "/piezo"
T0 = 1_700_000_000_000_000_000
TS = 1_000_000  # 1 kHz


def stamps(n: int) -> list[int]:
    return [T0 + k * TS for k in range(n)]


def record(path, messages, storage="mcap", run_info=True):
    """messages: list of (signal, stamp_ns, cdr bytes) in arrival order."""
    with BagRecorder(path, storage=storage) as rec:
        if run_info:
            rec.write_run_info(
                start_time_ns=T0,
                scenario="steps",
                channel_names=["left", "right"],
                sample_rate_hz=1000.0,
                timestamp_ns=T0 - 1,
            )
        for i, (signal, _stamp, data) in enumerate(messages):
            rec.write_raw(f"{NS}/{signal}", data, T0 + 10 * i)  # bag time = arrival order
    return rec


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_write_raw_then_load_two_channels(tmp_path, storage):
    n = 25
    names = ["left", "right"]
    msgs = []
    for k, s in enumerate(stamps(n)):
        msgs.append(("reference", s, joint_state_cdr(s, names, position=[k * 1e-7, -k * 1e-7])))
        msgs.append(("drive_voltage", s, joint_state_cdr(s, names, effort=[k * 0.1, -k * 0.1])))
        msgs.append(("displacement", s, joint_state_cdr(s, names, position=[k * 2e-7, -k])))
        msgs.append(("temperature", s, temperature_cdr(s, 20.0 + k, frame_id="rig")))
    rec = record(tmp_path / storage, msgs, storage=storage)
    assert rec.message_counts[f"{NS}/displacement"] == n
    assert rec.message_counts[f"{NS}/run_info"] == 1

    left = load_run(tmp_path / storage)
    assert left.channel == "left"  # default: first name
    assert left.t0_ns == T0  # RunInfo start_time
    assert np.array_equal(left.time, np.arange(n) / 1000.0)
    assert np.array_equal(left.reference, np.arange(n) * 1e-7)
    assert np.array_equal(left.drive_voltage, np.arange(n) * 0.1)
    assert np.array_equal(left.temperature, 20.0 + np.arange(n))
    assert left.voltage_command is None and left.shaped_reference is None
    assert left.run_info["scenario"] == "steps"
    assert left.sample_rate_hz == 1000.0

    right = load_run(tmp_path / storage, channel="right")
    assert right.channel == "right"
    assert np.array_equal(right.displacement, -np.arange(n, dtype=float))


def test_alignment_by_stamp_reordered_duplicated_and_missing(tmp_path):
    """Documented behaviour: samples are matched by header stamp, not arrival order; a
    repeated stamp keeps the first sample received; a stamp a topic lacks is NaN."""
    s = stamps(6)
    names = ["a"]
    msgs = [("reference", st, joint_state_cdr(st, names, position=[k])) for k, st in enumerate(s)]
    order = [3, 0, 1, 5, 2]  # arrives out of order, stamp 4 never arrives
    msgs += [
        ("displacement", s[k], joint_state_cdr(s[k], names, position=[10.0 * k])) for k in order
    ]
    msgs.append(("displacement", s[1], joint_state_cdr(s[1], names, position=[-1.0])))  # duplicate
    record(tmp_path / "b", msgs, run_info=False)

    run = load_run(tmp_path / "b")
    assert run.t0_ns == s[0]  # no RunInfo: first stamp
    assert np.array_equal(run.reference, np.arange(6.0))
    np.testing.assert_array_equal(run.displacement, [0.0, 10.0, 20.0, 30.0, np.nan, 50.0])
    assert run.missing_samples == {"displacement": 1}
    assert run.duplicate_samples == {"displacement": 1}
    assert run.run_info == {}

    raw_stamps, values = read_topic_series(tmp_path / "b", "/piezo/displacement")
    assert raw_stamps.tolist() == [s[k] for k in order] + [s[1]]  # bag order, untouched
    assert values.tolist() == [10.0 * k for k in order] + [-1.0]


def test_recorder_life_cycle_and_errors(tmp_path):
    path = tmp_path / "r"
    rec = BagRecorder(path, topics={"/piezo/displacement": "sensor_msgs/JointState"})
    assert rec.topics["/piezo/run_info"] == "piezo_openloop_interfaces/msg/RunInfo"
    with pytest.raises(RunDataError, match="before open"):
        rec.write_raw("/piezo/displacement", b"", 0)
    rec.open()
    assert rec.is_open
    with pytest.raises(RunDataError, match="already exists"):
        BagRecorder(path)
    with pytest.raises(RunDataError, match="not declared"):
        rec.write_raw("/piezo/reference", b"", 0)
    data = joint_state_cdr(T0, ["a"], position=[1.5])
    rec.write_raw("/piezo/displacement", data, T0)
    rec.close()
    rec.close()  # idempotent
    rec.write_raw("/piezo/displacement", data, T0)  # after close: dropped, counted
    assert rec.dropped_after_close == 1
    assert rec.message_counts == {"/piezo/displacement": 1, "/piezo/run_info": 0}
    with pytest.raises(RunDataError, match="already opened"):
        rec.open()
    with Reader(path) as reader:
        assert reader.message_count == 1
        (conn,) = [c for c in reader.connections if c.topic == "/piezo/displacement"]
        assert conn.msgtype == "sensor_msgs/msg/JointState"
        assert conn.digest == typestore().hash_rihs01("sensor_msgs/msg/JointState")
        assert next(reader.messages(connections=[conn]))[2] == data  # the exact bytes


def test_recorder_argument_errors(tmp_path):
    with pytest.raises(ValueError, match="storage"):
        BagRecorder(tmp_path / "x", storage="bag")
    with pytest.raises(ValueError, match="unknown message type"):
        BagRecorder(tmp_path / "x", topics={"/piezo/a": "nope_msgs/msg/Nope"})
    with pytest.raises(ValueError, match="fully qualified"):
        BagRecorder(tmp_path / "x", topics={"relative": "sensor_msgs/msg/JointState"})
    assert set(run_topics("/ns")) >= {"/ns/reference", "/ns/temperature", "/ns/run_info"}


def test_context_manager_keeps_data_on_exception(tmp_path):
    data = joint_state_cdr(T0, ["a"], position=[2.0])
    with pytest.raises(KeyboardInterrupt), BagRecorder(tmp_path / "k") as rec:
        rec.write_raw("/piezo/displacement", data, T0)
        raise KeyboardInterrupt
    assert not rec.is_open
    assert load_run(tmp_path / "k").displacement.tolist() == [2.0]


def test_close_from_signal_handler_during_write_is_deferred(tmp_path):
    """A close() re-entering from the same thread while write_raw holds the lock (as a
    signal handler would) is deferred to the end of that write, which still lands."""
    rec = BagRecorder(tmp_path / "s").open()
    writer = rec._writer
    original = writer.write

    def write_then_interrupt(*args):
        original(*args)
        rec.close()  # what a SIGINT handler would do here
        assert rec.is_open  # deferred

    writer.write = write_then_interrupt
    rec.write_raw("/piezo/displacement", joint_state_cdr(T0, ["a"], position=[3.0]), T0)
    assert not rec.is_open
    assert load_run(tmp_path / "s").displacement.tolist() == [3.0]


def test_wrong_type_and_missing_field_are_reported(tmp_path):
    with BagRecorder(
        tmp_path / "w", topics={"/piezo/voltage_command": "sensor_msgs/msg/JointState"}
    ) as rec:
        rec.write_raw("/piezo/voltage_command", joint_state_cdr(T0, ["a"], position=[1.0]), T0)
    with pytest.raises(RunDataError, match="no effort value for channel 'a'"):
        load_run(tmp_path / "w")
    with BagRecorder(
        tmp_path / "v", topics={"/piezo/displacement": "sensor_msgs/msg/Temperature"}
    ) as rec:
        rec.write_raw("/piezo/displacement", temperature_cdr(T0, 1.0), T0)
    with pytest.raises(RunDataError, match="expected sensor_msgs/msg/JointState"):
        load_run(tmp_path / "v")


def test_run_info_of_another_definition_is_read_from_the_bag(tmp_path):
    """A bag written with an older RunInfo (fewer fields) is decoded with the definition
    stored in the bag; absent fields keep their defaults."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    old_def = "builtin_interfaces/Time start_time\nstring scenario\nfloat64 sample_rate_hz\n"
    old = get_typestore(Stores.EMPTY)
    old.register(get_types_from_msg(old_def, "piezo_openloop/msg/RunInfo"))
    types = old.types
    msg = types["piezo_openloop/msg/RunInfo"](
        start_time=types["builtin_interfaces/msg/Time"](sec=7, nanosec=0),
        scenario="legacy",
        sample_rate_hz=500.0,
    )
    with Writer(tmp_path / "old", version=9) as writer:
        info_conn = writer.add_connection("/piezo/run_info", msg.__msgtype__, typestore=old)
        writer.write(info_conn, 0, bytes(old.serialize_cdr(msg, msg.__msgtype__)))
        disp = writer.add_connection(
            "/piezo/displacement", "sensor_msgs/msg/JointState", typestore=typestore()
        )
        for k in range(3):
            stamp = 7_000_000_000 + k * 2_000_000
            writer.write(disp, stamp, joint_state_cdr(stamp, ["a"], position=[k]))
    run = load_run(tmp_path / "old")
    assert run.run_info["scenario"] == "legacy" and run.run_info["stage_names"] == []
    assert run.t0_ns == 7_000_000_000 and run.sample_rate_hz == 500.0
    assert run.time.tolist() == [0.0, 0.002, 0.004]


def test_concurrent_writers_and_close(tmp_path):
    import threading

    data = joint_state_cdr(T0, ["a"], position=[1.0])
    rec = BagRecorder(tmp_path / "t").open()

    def writer(topic):
        for k in range(500):
            rec.write_raw(topic, data, T0 + k)

    threads = [
        threading.Thread(target=writer, args=(f"{NS}/{s}",)) for s in ("reference", "displacement")
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    rec.close()
    counts = rec.message_counts
    assert counts[f"{NS}/reference"] == 500 and counts[f"{NS}/displacement"] == 500
    with Reader(tmp_path / "t") as reader:
        assert reader.message_count == 1000
