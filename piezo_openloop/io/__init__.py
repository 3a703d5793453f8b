"""Run data IO: rosbag2 bags (through rosbags) and lab CSV files.  No rclpy here.

- :func:`load_run` reads a run from a bag directory or a lab CSV into a :class:`RunData`.
- :class:`BagRecorder` writes raw CDR bytes (the ``recorder`` node) plus one RunInfo.
- :func:`write_run_bag` / :func:`write_lab_csv` write an offline run.
- Feedforward CSVs: :func:`read_reference_csv`, :func:`write_drive_csv`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from piezo_openloop.errors import RunDataError
from piezo_openloop.signals import SIGNALS

if TYPE_CHECKING:
    from .bag import (
        BagRecorder,
        read_bag_run,
        read_topic_series,
        run_topics,
        topic_name,
    )
    from .bag_writer import write_run_bag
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

# The names above, each from its module, imported on first use (PEP 562): a node process
# imports piezo_openloop.io.blocks for its messages, and importing .bag here would cost
# it rosbags (about 0.15 s of CPU per process; only the recorder writes a bag).
_MODULE_OF = {
    "BagRecorder": "bag",
    "read_bag_run": "bag",
    "read_topic_series": "bag",
    "run_topics": "bag",
    "topic_name": "bag",
    "write_run_bag": "bag_writer",
    "lab_csv_channels": "lab_csv",
    "read_drive_csv": "lab_csv",
    "read_lab_csv": "lab_csv",
    "read_reference_csv": "lab_csv",
    "write_drive_csv": "lab_csv",
    "write_lab_csv": "lab_csv",
    "write_reference_csv": "lab_csv",
    "load_run": "load",
    "RunData": "run_data",
    "RUN_INFO_MSGTYPE": "runinfo",
    "RunInfo": "runinfo",
}


def __getattr__(name: str) -> object:
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_MODULE_OF})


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
