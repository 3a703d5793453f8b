"""rosbag2 bags (mcap or sqlite3) through the ``rosbags`` library; no rclpy.

- :class:`BagRecorder` (:mod:`.recorder`) writes raw CDR bytes received by the
  ``recorder`` node straight into a bag (no decode), plus one RunInfo message.
- :func:`~piezo_openloop.io.bag_writer.write_run_bag` (in :mod:`..bag_writer`) writes
  an offline :class:`RunData`, in time order and small chunks.
- :func:`read_bag_run` (used by ``load_run``) and :func:`read_topic_series` read back
  (:mod:`.read`); :func:`check_bag_folder` tells a finalized bag from what a killed
  recorder leaves (:mod:`.folder`).
- :mod:`.names`: the topic layout, message type names, storage plugins.
- :mod:`.qos`: each topic's ``offered_qos_profiles`` (what its publishers offered).

Topic layout (docs/interfaces.md): ``<namespace>/<signal>`` for the signals in
:data:`~piezo_openloop.io.run_data.SIGNALS`, plus ``<namespace>/run_info``; the default
namespace is ``/piezo``.  Every connection carries its message definition and RIHS01
hash, so Foxglove and ``ros2 bag info`` can read the mcap files.  Bags are rosbag2
format version 9 (Kilted); rosbags writes only versions 8 and 9.
"""

from __future__ import annotations

from piezo_openloop.signals import SIGNAL_FIELDS

from ..cdr import joint_state_cdr, temperature_cdr
from .folder import (
    MCAP_MAGIC,
    check_bag_folder,
    storage_files,
)
from .names import (
    BAG_VERSION,
    DEFAULT_NAMESPACE,
    RUN_INFO_TOPIC,
    STORAGES,
    normalize_msgtype,
    run_topics,
    topic_name,
)
from .qos import GRAPH_OFFERS, adapt_to_offers, read_offered_qos
from .read import end_of_run_stamp, hold_last, read_bag_run, read_raw_topic, read_topic_series
from .recorder import BagRecorder

__all__ = [
    "BAG_VERSION",
    "DEFAULT_NAMESPACE",
    "GRAPH_OFFERS",
    "MCAP_MAGIC",
    "RUN_INFO_TOPIC",
    "SIGNAL_FIELDS",
    "STORAGES",
    "BagRecorder",
    "adapt_to_offers",
    "check_bag_folder",
    "end_of_run_stamp",
    "hold_last",
    "joint_state_cdr",
    "normalize_msgtype",
    "read_bag_run",
    "read_offered_qos",
    "read_raw_topic",
    "read_topic_series",
    "run_topics",
    "storage_files",
    "temperature_cdr",
    "topic_name",
]
