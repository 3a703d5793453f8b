"""What the benchmark scripts share (not a benchmark itself: make bench runs bench_*.py)."""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import Reader

from piezo_openloop.io import SIGNALS
from piezo_openloop.io.blocks import decode_block
from piezo_openloop.io.runinfo import typestore


def receive_times(bag: Path) -> dict[str, dict[int, int]]:
    """topic basename -> {sample stamp ns: recorder receive time ns of its message}."""
    store = typestore()
    out: dict[str, dict[int, int]] = {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            base = conn.topic.rpartition("/")[2]
            if base not in SIGNALS:
                continue
            series = out.setdefault(base, {})
            for _, t_ns, raw in reader.messages(connections=[conn]):
                if conn.msgtype == "trajectory_msgs/msg/JointTrajectory":
                    stamps = decode_block(raw)[0].tolist()
                else:
                    msg = store.deserialize_cdr(raw, conn.msgtype)
                    stamps = [msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec]
                for s in stamps:
                    series.setdefault(int(s), t_ns)
    return out
