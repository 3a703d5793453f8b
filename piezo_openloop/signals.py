"""The signals of a run: topic basename, message type, field and unit of each (no imports).

One sample stream per signal, in chain order.  The name is both the topic's basename
(``/<namespace>/<name>``) and the field of :class:`piezo_openloop.io.RunData`; see
docs/interfaces.md "Topics".
"""

from __future__ import annotations

from dataclasses import dataclass

JOINT_STATE_MSGTYPE = "sensor_msgs/msg/JointState"
TEMPERATURE_MSGTYPE = "sensor_msgs/msg/Temperature"
# samples_per_message B > 1: B samples of every JointState signal per message
# (docs/interfaces.md "Sample messages"; piezo_openloop/io/blocks.py)
JOINT_TRAJECTORY_MSGTYPE = "trajectory_msgs/msg/JointTrajectory"
#: ``header.frame_id`` of the end-of-stream message: a message of the signal's type that
#: holds no sample (JointState: no position, velocity or effort; JointTrajectory: no
#: points), stamped with the last sample's stamp, sent once after a run's last sample
#: and forwarded by every node of the chain after its own last sample
#: (docs/interfaces.md "End of stream")
END_OF_STREAM = "end_of_stream"
#: history depth (messages) of every sample topic's QoS: what the chain can buffer is
#: HISTORY_DEPTH * samples_per_message / sample_rate_hz seconds of samples
HISTORY_DEPTH = 10000


@dataclass(frozen=True)
class Signal:
    """One sample stream: ``msgtype`` carries the value in ``field`` (one entry per
    channel, except Temperature), in ``unit``."""

    name: str
    msgtype: str
    field: str
    unit: str


SIGNAL_TABLE: tuple[Signal, ...] = (
    Signal("reference", JOINT_STATE_MSGTYPE, "position", "m"),
    Signal("shaped_reference", JOINT_STATE_MSGTYPE, "position", "m"),
    Signal("creep_compensated_reference", JOINT_STATE_MSGTYPE, "position", "m"),
    Signal("voltage_command", JOINT_STATE_MSGTYPE, "effort", "V"),
    Signal("drive_voltage", JOINT_STATE_MSGTYPE, "effort", "V"),
    Signal("displacement", JOINT_STATE_MSGTYPE, "position", "m"),
    Signal("temperature", TEMPERATURE_MSGTYPE, "temperature", "degC"),
)

SIGNALS: tuple[str, ...] = tuple(s.name for s in SIGNAL_TABLE)
# Signals that other people's nodes may publish: a lab's sensor driver (displacement,
# temperature) or an assembly planner streaming references (reference).  Their
# subscriptions take the QoS the parameter ``input_qos`` chooses.
EXTERNAL_SIGNALS: tuple[str, ...] = ("reference", "displacement", "temperature")
SIGNAL_UNITS: dict[str, str] = {s.name: s.unit for s in SIGNAL_TABLE}
SIGNAL_FIELDS: dict[str, tuple[str, str]] = {s.name: (s.msgtype, s.field) for s in SIGNAL_TABLE}
