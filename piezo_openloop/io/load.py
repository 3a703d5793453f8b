"""Reading a run from any file: a rosbag2 bag or a lab CSV (:func:`load_run`)."""

from __future__ import annotations

from pathlib import Path

from piezo_openloop.errors import RunDataError

from .bag import read_bag_run
from .lab_csv import read_lab_csv
from .run_data import RunData, is_bag_path


def load_run(path: str | Path, channel: str | None = None) -> RunData:
    """Read a run from a rosbag2 directory (mcap or sqlite3) or a lab CSV file.

    Bag alignment: samples of the signal topics are matched by exact header stamp
    (integer ns), never by arrival order.  The time grid is the union of all stamps; a
    signal lacking a stamp gets NaN there (counted in ``missing_samples``); a stamp seen
    twice on one topic keeps the first message in bag order (counted in
    ``duplicate_samples``); a topic absent from the bag, or declared but empty, is None.
    ``time`` counts from RunInfo ``start_time`` (when present and not after the first
    stamp), else from the first stamp; ``t0_ns`` holds that origin.

    Args:
        path: rosbag2 directory (or its ``.mcap``/``.db3`` file), or a lab CSV file.
        channel: JointState channel name to select; default the first name.  A
            single-channel CSV holds one channel (a ``channel`` that differs from it is
            an error); a multi-channel CSV (``voltage_<c>``, ``displacement_<c>``
            columns) gives the channel asked for, default its first.

    Raises:
        RunDataError: the path is missing, of unknown kind, or its content is malformed.
    """
    path = Path(path)
    if not path.exists():
        raise RunDataError(f"{path}: no such file or directory")
    if is_bag_path(path):
        return read_bag_run(path, channel=channel)
    return read_lab_csv(path, channel)
