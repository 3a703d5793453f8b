"""Bag names and metadata: the topic layout of a run, message type names, storage
plugins and the rosbag2 format version (docs/interfaces.md "Bags")."""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import StoragePlugin

from piezo_openloop.errors import RunDataError
from piezo_openloop.signals import SIGNAL_FIELDS, SIGNALS

from ..runinfo import RUN_INFO_MSGTYPE

DEFAULT_NAMESPACE = "/piezo"
RUN_INFO_TOPIC = "run_info"
BAG_VERSION = 9
STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


def topic_name(signal: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """Fully qualified topic of ``signal`` ("reference", ..., "run_info") in ``namespace``."""
    return f"{namespace.rstrip('/')}/{signal}"


def run_topics(namespace: str = DEFAULT_NAMESPACE) -> dict[str, str]:
    """Topic -> message type for every signal of a run plus run_info."""
    topics = {topic_name(s, namespace): SIGNAL_FIELDS[s][0] for s in SIGNALS}
    topics[topic_name(RUN_INFO_TOPIC, namespace)] = RUN_INFO_MSGTYPE
    return topics


def normalize_msgtype(msgtype: str) -> str:
    """``sensor_msgs/JointState`` -> ``sensor_msgs/msg/JointState`` (ROS 2 form)."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return msgtype


def _storage_plugin(storage: str) -> StoragePlugin:
    try:
        return STORAGES[storage]
    except (KeyError, TypeError):
        raise ValueError(f"storage: expected one of {sorted(STORAGES)}, got {storage!r}") from None


def _refuse_existing(path: Path) -> None:
    if path.exists():
        raise RunDataError(f"{path}: bag directory already exists (not overwriting)")
