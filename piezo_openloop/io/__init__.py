"""Run data IO: rosbag2 bags (through rosbags) and lab CSV files.  No rclpy here.

- :func:`load_run` reads a run from a bag directory or a lab CSV into a :class:`RunData`.
- :class:`BagRecorder` writes raw CDR bytes (the ``recorder`` node) plus one RunInfo.
- :func:`write_run_bag` / :func:`write_lab_csv` write an offline run.
- Feedforward CSVs: :func:`read_reference_csv`, :func:`write_drive_csv`.
"""

from piezo_openloop.errors import RunDataError
from piezo_openloop.signals import SIGNALS

from .bag import (
    BagRecorder,
    read_bag_run,
    read_topic_series,
    run_topics,
    topic_name,
    write_run_bag,
)
from .lab_csv import (
    lab_csv_channels,
    read_drive_csv,
    read_lab_csv,
    read_reference_csv,
    write_drive_csv,
    write_lab_csv,
    write_reference_csv,
)
from .load import load_run
from .run_data import RunData
from .runinfo import RUN_INFO_MSGTYPE, RunInfo

__all__ = [
    "RUN_INFO_MSGTYPE",
    "SIGNALS",
    "BagRecorder",
    "RunData",
    "RunDataError",
    "RunInfo",
    "lab_csv_channels",
    "load_run",
    "read_bag_run",
    "read_drive_csv",
    "read_lab_csv",
    "read_reference_csv",
    "read_topic_series",
    "run_topics",
    "topic_name",
    "write_drive_csv",
    "write_lab_csv",
    "write_reference_csv",
    "write_run_bag",
]
