"""RunInfo under its two names: new bags carry ``piezo_openloop_interfaces/msg/RunInfo``
with its definition embedded (mcap schema, sqlite3 ``message_definitions``), and bags
written under the old name ``piezo_openloop/msg/RunInfo`` still read (load, reindex)."""

from __future__ import annotations

import sqlite3

import pytest
import yaml
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from piezo_openloop.io import BagRecorder, load_run
from piezo_openloop.io.bag import STORAGES, joint_state_cdr
from piezo_openloop.io.reindex import reindex_bag
from piezo_openloop.io.runinfo import LEGACY_RUN_INFO_MSGTYPE, RUN_INFO_MSGTYPE, typestore

T0 = 7_000_000_000
# msg_defs/RunInfo.msg as it was before piezo_openloop_interfaces, verbatim
OLD_MSGDEF = """\
# piezo_openloop/msg/RunInfo: how a run was made.
# The recorder writes one on <namespace>/run_info (default /piezo/run_info) at the start
# of every bag; offline tools write one too.  Serialised with rosbags (no rosidl build).
builtin_interfaces/Time start_time  # header stamp of sample k = 0 (t_start of the run)
string package_version              # piezo_openloop.__version__ that made the run
string config_yaml                  # full configuration snapshot (ROS 2 params YAML)
string scenario                     # reference scenario name
string[] stage_names                # compensator stages in chain order
bool[] stage_enabled                # one entry per stage_names entry
string plant_preset                 # simulated plant preset, "" for real hardware
string[] channel_names              # actuator channels, as in JointState.name
float64 sample_rate_hz              # Hz
string notes                        # free text
"""


def write_old_bag(path, storage: str) -> None:
    """A bag as piezo_openloop wrote it before: RunInfo under the old name, its own store."""
    import numpy as np

    old = get_typestore(Stores.ROS2_KILTED)
    old.register(get_types_from_msg(OLD_MSGDEF, LEGACY_RUN_INFO_MSGTYPE))
    types = old.types
    msg = types[LEGACY_RUN_INFO_MSGTYPE](
        start_time=types["builtin_interfaces/msg/Time"](sec=7, nanosec=0),
        package_version="0.1.0",
        config_yaml="/**:\n  ros__parameters: {}\n",
        scenario="legacy",
        stage_names=["input_shaper"],
        stage_enabled=np.array([True]),
        plant_preset="bimorph",
        channel_names=["a"],
        sample_rate_hz=500.0,
        notes="",
    )
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
        info = writer.add_connection("/piezo/run_info", LEGACY_RUN_INFO_MSGTYPE, typestore=old)
        writer.write(info, 0, bytes(old.serialize_cdr(msg, LEGACY_RUN_INFO_MSGTYPE)))
        disp = writer.add_connection(
            "/piezo/displacement", "sensor_msgs/msg/JointState", typestore=old
        )
        for k in range(3):
            stamp = T0 + k * 2_000_000
            writer.write(disp, stamp, joint_state_cdr(stamp, ["a"], position=[k]))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_written_under_the_old_name_still_reads(tmp_path, storage):
    write_old_bag(tmp_path / "old", storage)
    with Reader(tmp_path / "old") as reader:
        assert reader.topics["/piezo/run_info"].msgtype == LEGACY_RUN_INFO_MSGTYPE
    run = load_run(tmp_path / "old")
    assert run.run_info["scenario"] == "legacy" and run.run_info["plant_preset"] == "bimorph"
    assert run.run_info["stage_names"] == ["input_shaper"]
    assert run.t0_ns == T0 and run.sample_rate_hz == 500.0


def test_reindex_keeps_a_bag_of_the_old_name_readable(tmp_path):
    """reindex rebuilds an unfinalized bag (no metadata.yaml) of the old name as it is."""
    bag = tmp_path / "old"
    write_old_bag(bag, "mcap")
    (bag / "metadata.yaml").unlink()
    reindex_bag(bag)
    with Reader(bag) as reader:
        assert reader.topics["/piezo/run_info"].msgtype == LEGACY_RUN_INFO_MSGTYPE
    assert load_run(bag).run_info["scenario"] == "legacy"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_new_bags_carry_the_new_name_with_its_definition(tmp_path, storage):
    """What a reader without piezo_openloop_interfaces needs: the type name, the
    definition text and the RIHS01 hash, in the bag itself."""
    with BagRecorder(tmp_path / "new", storage=storage) as rec:
        rec.write_run_info(scenario="steps", timestamp_ns=T0)
        rec.write_raw("/piezo/displacement", joint_state_cdr(T0, ["a"], position=[0.0]), T0)
    digest = typestore().hash_rihs01(RUN_INFO_MSGTYPE)
    with Reader(tmp_path / "new") as reader:
        conn = reader.topics["/piezo/run_info"]
        assert conn.msgtype == RUN_INFO_MSGTYPE
        (c,) = [c for c in reader.connections if c.topic == "/piezo/run_info"]
        assert c.digest == digest
        assert "string config_yaml" in c.msgdef.data and "builtin_interfaces/Time" in c.msgdef.data
    if storage == "sqlite3":
        (db,) = (tmp_path / "new").glob("*.db3")
        con = sqlite3.connect(db)
        try:
            rows = con.execute(
                "SELECT encoding, encoded_message_definition, type_description_hash "
                "FROM message_definitions WHERE topic_type = ?",
                (RUN_INFO_MSGTYPE,),
            ).fetchall()
            (hash_,) = con.execute(
                "SELECT type_description_hash FROM topics WHERE name = '/piezo/run_info'"
            ).fetchone()
        finally:
            con.close()
        assert len(rows) == 1 and rows[0][0] == "ros2msg" and rows[0][2] == digest
        assert "string scenario" in rows[0][1] and hash_ == digest
    meta = yaml.safe_load((tmp_path / "new" / "metadata.yaml").read_text())
    topics = {
        t["topic_metadata"]["name"]: t["topic_metadata"]
        for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    assert topics["/piezo/run_info"]["type"] == RUN_INFO_MSGTYPE
    assert topics["/piezo/run_info"]["type_description_hash"] == digest
    assert load_run(tmp_path / "new").run_info["scenario"] == "steps"
