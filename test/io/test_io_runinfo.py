"""RunInfo message definition, registration and serialisation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from piezo_openloop.io.runinfo import (
    LEGACY_RUN_INFO_MSGTYPE,
    ROS_STORE,
    RUN_INFO_MSG_FILE,
    RUN_INFO_MSGTYPE,
    RunInfo,
    deserialize_run_info,
    run_info_msgdef,
    serialize_run_info,
    typestore,
)

REPO = Path(__file__).resolve().parents[2]
INTERFACE_MSG = REPO / "piezo_openloop_interfaces" / "msg" / "RunInfo.msg"


def test_the_one_definition_is_the_interfaces_package_msg_file():
    """rosbags reads the file rosidl generates the interface from (io/RunInfo.msg links
    to it), and the type name is that package's."""
    assert RUN_INFO_MSGTYPE == "piezo_openloop_interfaces/msg/RunInfo"
    assert RUN_INFO_MSG_FILE.resolve() == INTERFACE_MSG.resolve()
    assert run_info_msgdef() == INTERFACE_MSG.read_text(encoding="utf-8")
    assert not (REPO / "msg_defs").exists()


def test_registered_on_a_ros2_store():
    assert ROS_STORE.value.startswith("ros2_")
    store = typestore()
    assert RUN_INFO_MSGTYPE in store.types
    names = [name for name, _ in store.fielddefs[RUN_INFO_MSGTYPE][1]]
    assert names[0] == "start_time" and "config_yaml" in names and "stage_enabled" in names
    # the name of bags written before piezo_openloop_interfaces: the same fields
    assert store.fielddefs[LEGACY_RUN_INFO_MSGTYPE] == store.fielddefs[RUN_INFO_MSGTYPE]
    assert store.hash_rihs01(LEGACY_RUN_INFO_MSGTYPE) != store.hash_rihs01(RUN_INFO_MSGTYPE)


@pytest.mark.parametrize("msg", ["JointState", "Temperature"])
def test_type_hashes_match_installed_ros_interfaces(msg):
    """The CDR layout rosbags uses is the one of the installed ROS 2 (Kilted) wheels."""
    description = Path(sys.prefix) / "share" / "sensor_msgs" / "msg" / f"{msg}.json"
    if not description.exists():
        pytest.skip("no ROS 2 sensor_msgs type description installed")
    data = json.loads(description.read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in data["type_hashes"]}
    assert typestore().hash_rihs01(f"sensor_msgs/msg/{msg}") == hashes[f"sensor_msgs/msg/{msg}"]


def test_serialise_round_trip_with_unicode_and_yaml():
    info = RunInfo(
        start_time_ns=1_700_000_000_987_654_321,
        package_version="0.1.0",
        config_yaml="/**:\n  ros__parameters:\n    gain: 2.5  # µm/V\n",
        scenario="staircase",
        stage_names=["input_shaper", "hysteresis_inverse"],
        stage_enabled=[False, True],
        plant_preset="stack_actuator",
        channel_names=["x", "y"],
        sample_rate_hz=10_000.0,
        notes="Δ test",
    )
    data = serialize_run_info(info)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian
    assert deserialize_run_info(data) == info
    assert RunInfo.from_dict({**info.to_dict(), "unknown": 1}) == info


def test_validation_names_the_field():
    with pytest.raises(ValueError, match="stage_enabled"):
        RunInfo(stage_names=["a", "b"], stage_enabled=[True])
    with pytest.raises(ValueError, match="start_time_ns"):
        RunInfo(start_time_ns=-1)
    with pytest.raises(ValueError, match="channel_names"):
        RunInfo(channel_names="left")
    with pytest.raises(ValueError, match="scenario"):
        RunInfo(scenario=3)


def test_corrupt_bytes_raise_run_data_error():
    from piezo_openloop.io import RunDataError

    with pytest.raises(RunDataError, match="RunInfo"):
        deserialize_run_info(b"\x00\x01\x00\x00\xff")
