"""Offline RunData -> bag (mcap, sqlite3) -> load_run, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from piezo_openloop.io import (
    RunData,
    RunDataError,
    RunInfo,
    load_run,
    read_topic_series,
    write_run_bag,
)
from piezo_openloop.io.bag import topic_name
from piezo_openloop.io.bag_writer import run_info_for
from piezo_openloop.io.runinfo import RUN_INFO_MSGTYPE, deserialize_run_info, typestore


def make_run(n: int = 400, fs: float = 1000.0, t0_ns: int = 0, **extra) -> RunData:
    rng = np.random.default_rng(7)
    t = np.arange(n) / fs
    ref = 5e-6 * np.sin(2 * np.pi * 3.0 * t) + rng.normal(0, 1e-9, n)
    info = RunInfo(
        scenario="sine_3hz",
        config_yaml="/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n",
        stage_names=["input_shaper", "creep_compensator", "hysteresis_inverse"],
        stage_enabled=[True, False, True],
        plant_preset="bimorph",
        channel_names=["finger_left"],
        package_version="0.1.0",
        notes="round trip",
        sample_rate_hz=fs,
        start_time_ns=t0_ns,
    )
    return RunData(
        time=t,
        reference=ref,
        shaped_reference=ref * 0.999,
        creep_compensated_reference=ref * 1.001,
        voltage_command=ref * 2e6 + rng.normal(0, 1e-3, n),
        drive_voltage=ref * 2e6,
        displacement=ref + rng.normal(0, 1e-8, n),
        temperature=25.0 + rng.normal(0, 0.01, n),
        channel="finger_left",
        sample_rate_hz=fs,
        run_info=info.to_dict(),
        t0_ns=t0_ns,
        **extra,
    )


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_bit_for_bit(tmp_path, storage):
    run = make_run(t0_ns=1_700_000_000_123_456_789)
    bag = tmp_path / "run"
    write_run_bag(bag, run, storage=storage)
    back = load_run(bag)
    assert back.identical_to(run)
    assert back.source == str(bag)
    assert back.missing_samples == {} and back.duplicate_samples == {}
    assert np.array_equal(back.stamp_ns, run.stamp_ns)
    suffix = {"mcap": ".mcap", "sqlite3": ".db3"}[storage]
    assert [p.suffix for p in bag.iterdir() if p.name != "metadata.yaml"] == [suffix]


def test_storage_is_detected_and_bare_file_readable(tmp_path):
    run = make_run(n=50)
    write_run_bag(tmp_path / "a", run, storage="sqlite3")
    (tmp_path / "a" / "metadata.yaml").unlink()  # as after a crash before close
    # the folder is no finalized bag: refused with the way out (test/faults: every command)
    with pytest.raises(RunDataError, match=r"no metadata\.yaml.*piezo-openloop reindex"):
        load_run(tmp_path / "a")
    # the storage file named as such is read
    assert load_run(next((tmp_path / "a").glob("*.db3"))).identical_to(run)


def test_run_info_present_and_decodable(tmp_path):
    run = make_run(n=20, t0_ns=5_000_000_000)
    bag = tmp_path / "b"
    written = write_run_bag(bag, run)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/piezo/run_info"]
        assert len(conns) == 1 and conns[0].msgtype == RUN_INFO_MSGTYPE
        assert conns[0].msgdef.data.startswith("builtin_interfaces/Time start_time")
        assert conns[0].digest == typestore().hash_rihs01(RUN_INFO_MSGTYPE)
        msgs = list(reader.messages(connections=conns))
    assert len(msgs) == 1
    _, bag_time, raw = msgs[0]
    assert bag_time == run.t0_ns  # first message of the bag in time order
    info = deserialize_run_info(raw)
    assert info == written
    assert info.stage_enabled == [True, False, True]
    assert info.start_time_ns == 5_000_000_000


def test_connections_carry_definitions_for_foxglove(tmp_path):
    write_run_bag(tmp_path / "c", make_run(n=5))
    with Reader(tmp_path / "c") as reader:
        for conn in reader.connections:
            assert conn.msgdef.data, conn.topic
            assert conn.digest.startswith("RIHS01_"), conn.topic
        js = next(c for c in reader.connections if c.topic == "/piezo/displacement")
        assert "MSG: std_msgs/Header" in js.msgdef.data
    data = next((tmp_path / "c").glob("*.mcap")).read_bytes()
    assert data.startswith(b"\x89MCAP0\r\n") and data.endswith(b"\x89MCAP0\r\n")
    # schema encoding and message encoding Foxglove expects for ROS 2
    assert b"ros2msg" in data and b"cdr" in data and RUN_INFO_MSGTYPE.encode() in data


def test_header_stamps_and_bag_times_are_exact(tmp_path):
    run = make_run(n=30, fs=10_000.0, t0_ns=123)
    write_run_bag(tmp_path / "d", run)
    stamps, values = read_topic_series(tmp_path / "d", "/piezo/drive_voltage")
    assert np.array_equal(stamps, run.stamp_ns)
    assert np.array_equal(values, run.drive_voltage)
    with Reader(tmp_path / "d") as reader:
        conns = [c for c in reader.connections if c.topic == "/piezo/voltage_command"]
        bag_times = [t for _, t, _ in reader.messages(connections=conns)]
    assert bag_times == run.stamp_ns.tolist()


def test_effort_and_position_fields_follow_interfaces(tmp_path):
    run = make_run(n=3)
    write_run_bag(tmp_path / "e", run)
    store = typestore()
    with Reader(tmp_path / "e") as reader:
        by_topic = {c.topic: c for c in reader.connections}
        for topic, field in (
            ("/piezo/voltage_command", "effort"),
            ("/piezo/reference", "position"),
        ):
            raw = next(reader.messages(connections=[by_topic[topic]]))[2]
            msg = store.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
            assert list(msg.name) == ["finger_left"]
            assert len(getattr(msg, field)) == 1
            other = "position" if field == "effort" else "effort"
            assert len(getattr(msg, other)) == 0


def test_missing_topic_is_none_and_nan_samples_are_missing(tmp_path):
    run = make_run(n=10)
    disp = run.displacement.copy()
    disp[[2, 5]] = np.nan
    partial = RunData(
        time=run.time,
        reference=run.reference,
        drive_voltage=run.drive_voltage,
        displacement=disp,
        channel=run.channel,
        run_info=run.run_info,
    )
    write_run_bag(tmp_path / "f", partial)
    back = load_run(tmp_path / "f")
    assert back.temperature is None and back.voltage_command is None
    assert back.missing_samples == {"displacement": 2}
    assert np.isnan(back.displacement[[2, 5]]).all()
    assert back.identical_to(partial)


def test_namespace_and_run_info_defaults(tmp_path):
    run = make_run(n=10)
    bare = RunData(time=run.time, displacement=run.displacement, sample_rate_hz=0)
    assert bare.sample_rate_hz == 1000.0
    write_run_bag(tmp_path / "g", bare, namespace="/rig2")
    back = load_run(tmp_path / "g")
    assert back.channel == "actuator"
    assert back.run_info["channel_names"] == ["actuator"]
    assert back.run_info["package_version"]
    assert run_info_for(bare).start_time_ns == 0
    assert topic_name("displacement", "/rig2/") == "/rig2/displacement"


def test_refuses_existing_directory_and_bad_storage(tmp_path):
    run = make_run(n=5)
    (tmp_path / "exists").mkdir()
    with pytest.raises(RunDataError, match="already exists"):
        write_run_bag(tmp_path / "exists", run)
    with pytest.raises(ValueError, match="storage"):
        write_run_bag(tmp_path / "new", run, storage="rosbag1")
    assert not (tmp_path / "new").exists()


def test_failed_offline_write_leaves_no_half_bag(tmp_path):
    run = make_run(n=5, t0_ns=2**31 * 1_000_000_000 - 2_000_000)  # stamps overflow int32 sec
    with pytest.raises(ValueError, match="stamp"):
        write_run_bag(tmp_path / "h", run)
    assert not (tmp_path / "h").exists()


def test_load_run_errors_name_the_path(tmp_path):
    with pytest.raises(RunDataError, match="no such file"):
        load_run(tmp_path / "nope")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(RunDataError, match="not a rosbag2 directory"):
        load_run(tmp_path / "empty_dir")
    write_run_bag(tmp_path / "i", make_run(n=5))
    with pytest.raises(RunDataError, match="channel 'nope' not in names"):
        load_run(tmp_path / "i", channel="nope")
