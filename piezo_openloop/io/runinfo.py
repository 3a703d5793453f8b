"""The ``piezo_openloop_interfaces/msg/RunInfo`` message: how a run was made, one per bag.

The type is defined once, in ``piezo_openloop_interfaces/msg/RunInfo.msg`` (the sibling
ament_cmake package that rosidl generates the ROS 2 interface from).  This package reads
the same file (``io/RunInfo.msg`` is a link to it, installed as package data) and
registers it with rosbags' type system on top of the ROS 2 Kilted store
(:data:`ROS_STORE`); messages are serialised with rosbags, never with rclpy, so no rosidl
build is needed to write or read a bag.

Bags written before the interfaces package existed name the same definition
``piezo_openloop/msg/RunInfo`` (:data:`LEGACY_RUN_INFO_MSGTYPE`): it is registered too, and
readers accept both names (:data:`RUN_INFO_MSGTYPES`).

Why Kilted: the ROS 2 wheels of this project are Kilted, and rosbags 0.11 ships
``Stores.ROS2_KILTED``.  ``sensor_msgs/msg/JointState``, ``sensor_msgs/msg/Temperature``,
``std_msgs/msg/Header`` and ``builtin_interfaces/msg/Time`` have identical field lists in
the Humble, Jazzy and Kilted stores, so the CDR bytes are the same for all three
distributions, and the RIHS01 type hashes rosbags computes equal the ``hash_string`` in the
wheels' ``share/sensor_msgs/msg/*.json`` (checked by a test when those files exist; for
RunInfo, against the ``RunInfo.json`` of the colcon-built interfaces package).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from piezo_openloop.errors import RunDataError

ROS_STORE = Stores.ROS2_KILTED
RUN_INFO_MSGTYPE = "piezo_openloop_interfaces/msg/RunInfo"
LEGACY_RUN_INFO_MSGTYPE = "piezo_openloop/msg/RunInfo"  # bags from before the interfaces
RUN_INFO_MSGTYPES = (RUN_INFO_MSGTYPE, LEGACY_RUN_INFO_MSGTYPE)
# piezo_openloop_interfaces/msg/RunInfo.msg (a link in the source tree, a copy once installed)
RUN_INFO_MSG_FILE = Path(__file__).with_name("RunInfo.msg")


@cache
def run_info_msgdef() -> str:
    """The text of ``RunInfo.msg`` (the one definition of the type)."""
    try:
        return RUN_INFO_MSG_FILE.read_text(encoding="utf-8")
    except OSError as exc:  # an install without its package data
        raise RunDataError(f"RunInfo definition missing: {RUN_INFO_MSG_FILE} ({exc})") from None


_NS_PER_S = 1_000_000_000


@cache
def typestore() -> Typestore:
    """The shared rosbags type store: ROS 2 Kilted messages plus RunInfo, under its name
    and under the legacy name (one definition)."""
    store = get_typestore(ROS_STORE)
    msgdef = run_info_msgdef()
    for name in RUN_INFO_MSGTYPES:
        store.register(get_types_from_msg(msgdef, name))
    return store


def _str_list(value: Any, name: str) -> list[str]:
    if isinstance(value, str) or not hasattr(value, "__iter__"):
        raise ValueError(f"RunInfo.{name}: expected a list of strings, got {value!r}")
    return [str(v) for v in value]


@dataclass
class RunInfo:
    """The fields of one RunInfo message (see ``piezo_openloop_interfaces/msg/RunInfo.msg``).

    ``start_time_ns`` is the header stamp of sample k = 0 as integer nanoseconds since the
    stamp epoch (ROS time); the message carries it as ``builtin_interfaces/Time``.
    ``sample_rate_hz`` in Hz.  ``stage_enabled`` has one entry per ``stage_names`` entry.
    """

    start_time_ns: int = 0
    package_version: str = ""
    config_yaml: str = ""
    scenario: str = ""
    stage_names: list[str] = field(default_factory=list)
    stage_enabled: list[bool] = field(default_factory=list)
    plant_preset: str = ""
    channel_names: list[str] = field(default_factory=list)
    sample_rate_hz: float = 0.0
    notes: str = ""

    def __post_init__(self) -> None:
        self.start_time_ns = int(self.start_time_ns)
        if not 0 <= self.start_time_ns < 2**31 * _NS_PER_S:
            raise ValueError(
                f"RunInfo.start_time_ns: {self.start_time_ns} is outside the range of "
                "builtin_interfaces/Time (0 <= t < 2**31 s)"
            )
        for name in ("package_version", "config_yaml", "scenario", "plant_preset", "notes"):
            value = getattr(self, name)
            if not isinstance(value, str):
                raise ValueError(f"RunInfo.{name}: expected a string, got {value!r}")
        self.stage_names = _str_list(self.stage_names, "stage_names")
        self.channel_names = _str_list(self.channel_names, "channel_names")
        self.stage_enabled = [bool(v) for v in self.stage_enabled]
        if len(self.stage_enabled) != len(self.stage_names):
            raise ValueError(
                f"RunInfo.stage_enabled: {len(self.stage_enabled)} entries for "
                f"{len(self.stage_names)} stage_names"
            )
        self.sample_rate_hz = float(self.sample_rate_hz)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (the form kept in ``RunData.run_info``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> RunInfo:
        """Build from a dict; keys that are not RunInfo fields are ignored."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


def serialize_run_info(info: RunInfo) -> bytes:
    """RunInfo -> CDR bytes (little endian, with encapsulation header), via rosbags."""
    store = typestore()
    types = store.types
    sec, nanosec = divmod(info.start_time_ns, _NS_PER_S)
    msg = types[RUN_INFO_MSGTYPE](
        start_time=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
        package_version=info.package_version,
        config_yaml=info.config_yaml,
        scenario=info.scenario,
        stage_names=list(info.stage_names),
        stage_enabled=np.array(info.stage_enabled, dtype=bool),
        plant_preset=info.plant_preset,
        channel_names=list(info.channel_names),
        sample_rate_hz=info.sample_rate_hz,
        notes=info.notes,
    )
    return bytes(store.serialize_cdr(msg, RUN_INFO_MSGTYPE, little_endian=True))


def run_info_from_message(msg: Any) -> RunInfo:
    """A deserialised RunInfo message (any compatible definition) -> :class:`RunInfo`.

    Fields missing from an older definition keep their defaults.
    """
    values: dict[str, Any] = {}
    for f in fields(RunInfo):
        if f.name == "start_time_ns":
            stamp = getattr(msg, "start_time", None)
            if stamp is not None:
                values["start_time_ns"] = int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)
        elif hasattr(msg, f.name):
            value = getattr(msg, f.name)
            values[f.name] = value.tolist() if hasattr(value, "tolist") else value
    return RunInfo(**values)


def deserialize_run_info(
    data: bytes | memoryview,
    store: Typestore | None = None,
    msgtype: str = RUN_INFO_MSGTYPE,
) -> RunInfo:
    """CDR bytes -> :class:`RunInfo`; ``store`` may carry the definition found in a bag,
    ``msgtype`` the name the bag gives it (:data:`RUN_INFO_MSGTYPES`)."""
    store = store or typestore()
    try:
        msg = store.deserialize_cdr(data, msgtype)
    except Exception as exc:  # rosbags raises several types for corrupt data
        raise RunDataError(f"cannot decode {msgtype}: {exc}") from None
    return run_info_from_message(msg)
