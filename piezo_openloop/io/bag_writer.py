"""The offline bag writer (``piezo-openloop simulate``): a run as it is computed, in
time order, in small chunks, so that memory does not grow with the run's length and a
truncated file gives back all but its last chunk (``piezo-openloop reindex``).

- :class:`RunBagWriter` takes a run a slice at a time (one :class:`RunData` per
  channel, consecutive samples): the messages of every signal are written sorted by
  stamp (sample k of every topic before sample k + 1, as a recorder receives them), and
  every :data:`CHUNK_BYTES` of messages the file is put on disk (mcap: the chunk is
  closed; sqlite3: a commit), as the recorder node does every 0.5 s.
- :func:`write_run_bag` writes a whole run in one call through it.

Messages (docs/interfaces.md "Bags"): JointState per sample (``name`` = the channels, the
value in ``position`` or ``effort``) or Temperature, or with ``samples_per_message`` B > 1
the node graph's block form (B samples per JointTrajectory, one Temperature per
message at its first sample).  Header stamp and bag timestamp are both
``run.stamp_ns[k]``; NaN (missing) samples are not written.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.signals import (
    JOINT_STATE_MSGTYPE,
    JOINT_TRAJECTORY_MSGTYPE,
    SIGNAL_FIELDS,
    TEMPERATURE_MSGTYPE,
)

from .. import __version__
from .bag import DEFAULT_NAMESPACE, RUN_INFO_TOPIC, BagRecorder, topic_name
from .bag.names import _storage_plugin
from .bag.qos import graph_offer
from .blocks import encode_block, split_blocks
from .cdr import encode_joint_states, encode_temperatures, temperature_cdr
from .run_data import NS_PER_S, RunData
from .runinfo import RunInfo

#: bytes of messages between two flushes (an mcap chunk, a sqlite3 commit): a truncated
#: file loses at most about this much beyond its cut; the default 2 s run is about twenty
#: chunks
CHUNK_BYTES = 64 * 1024


def run_info_for(run: RunData, run_info: RunInfo | Mapping[str, Any] | None = None) -> RunInfo:
    """The RunInfo to store with ``run``: ``run_info`` (default ``run.run_info``) with
    ``start_time_ns = run.t0_ns`` and ``sample_rate_hz = run.sample_rate_hz``, and
    ``channel_names = [run.channel]`` and ``package_version`` filled in when empty."""
    if isinstance(run_info, RunInfo):
        info = RunInfo.from_dict(run_info.to_dict())
    else:
        info = RunInfo.from_dict(run.run_info if run_info is None else run_info)
    info.start_time_ns = run.t0_ns
    info.sample_rate_hz = float(run.sample_rate_hz or 0.0)
    if not info.channel_names:
        info.channel_names = [run.channel]
    if not info.package_version:
        info.package_version = __version__
    return info


class RunBagWriter:
    """A new bag written slice after slice of an offline run (see the module).

    ``open(first, run_info)`` takes the first slice (its signals are the bag's topics)
    and writes the RunInfo; ``write(slice)`` appends one; ``close()`` finalizes;
    ``abort()`` closes and removes the bag.  Each slice is one RunData per channel, on
    one time grid, continuing the previous one; with B > 1 every slice but the last
    must hold a multiple of B samples (the messages are those of the whole run).
    """

    def __init__(
        self,
        path: str | Path,
        storage: str = "mcap",
        namespace: str = DEFAULT_NAMESPACE,
        samples_per_message: int = 1,
        chunk_bytes: int = CHUNK_BYTES,
    ) -> None:
        _storage_plugin(storage)
        self.path = Path(path)
        self.storage = storage
        self.namespace = namespace
        self.samples_per_message = max(1, int(samples_per_message))
        self.chunk_bytes = int(chunk_bytes)
        self.samples = 0  # samples written per signal (the grid), so far
        self.messages = 0  # messages written (RunInfo included)
        self._rec: BagRecorder | None = None
        self._signals: list[str] = []
        self._names: list[str] = []
        self._unflushed = 0

    def open(
        self, first: Sequence[RunData], run_info: RunInfo | Mapping[str, Any] | None = None
    ) -> RunInfo:
        """Create the bag with the topics of ``first`` (not written yet) and write its
        RunInfo (at ``t0_ns``); its schemas are on disk at once.  Returns the RunInfo."""
        run = first[0]
        self._names = [r.channel for r in first]
        if len(set(self._names)) != len(self._names):
            raise ValueError(f"run: channel names {self._names} repeat")
        info = run_info_for(run, run_info)
        if len(first) > 1:
            info.channel_names = list(self._names)
        self._signals = list(run.signals())
        topics = {topic_name(s, self.namespace): SIGNAL_FIELDS[s][0] for s in self._signals}
        if self.samples_per_message > 1:
            topics = {
                t: JOINT_TRAJECTORY_MSGTYPE if m == JOINT_STATE_MSGTYPE else m
                for t, m in topics.items()
            }
        run_info_topic = topic_name(RUN_INFO_TOPIC, self.namespace)
        offers = {t: [graph_offer(t)] for t in topics}  # what the graph's publishers offer
        rec = BagRecorder(
            self.path, self.storage, topics, run_info_topic=run_info_topic, offered_qos=offers
        ).open()
        self._rec = rec  # from here on the bag is ours (abort() may remove it)
        rec.write_run_info(info, timestamp_ns=run.t0_ns)
        self.messages += 1
        rec.flush()  # schemas, channels and RunInfo: their own first chunk
        return info

    def write(self, runs: Sequence[RunData], should_stop: Callable[[], bool] | None = None) -> bool:
        """Append one slice (one RunData per channel) in stamp order, flushing every
        ``chunk_bytes``; ``should_stop`` is asked between flushes (a True stops the
        slice there, what was written stays).  Returns False when stopped."""
        rec = self._rec
        if rec is None:
            raise RuntimeError(f"{self.path}: write before open()")
        stamps, raws, order = self._messages(runs)
        write = rec.write_raw
        for i in order.tolist():
            data = raws[i]
            write(self._topic_of[i], data, int(stamps[i]))
            self.messages += 1
            self._unflushed += len(data)
            if self._unflushed >= self.chunk_bytes:
                rec.flush()
                self._unflushed = 0
                if should_stop is not None and should_stop():
                    return False
        self.samples += runs[0].time.size
        return True

    def _messages(self, runs: Sequence[RunData]) -> tuple[np.ndarray, list[bytes], np.ndarray]:
        """Every message of a slice: stamps, CDR bytes, the write order (by stamp, then
        by signal in chain order); sets ``_topic_of`` (topic per message)."""
        run = runs[0]
        if [r.channel for r in runs] != self._names:
            raise ValueError(f"run: channels {[r.channel for r in runs]}, not {self._names}")
        grid = run.stamp_ns
        for other in runs[1:]:
            if not np.array_equal(other.stamp_ns, grid):
                raise ValueError(f"run: channel '{other.channel}' has another time grid")
        if grid.size and (grid[0] < 0 or grid[-1] >= 2**31 * NS_PER_S):
            raise ValueError("run: stamps (t0_ns + time) outside builtin_interfaces/Time range")
        all_stamps: list[np.ndarray] = []
        raws: list[bytes] = []
        topic_of: list[str] = []
        for signal in self._signals:
            topic = topic_name(signal, self.namespace)
            msgtype, field_name = SIGNAL_FIELDS[signal]
            if msgtype == TEMPERATURE_MSGTYPE:
                values = _signal(run, signal)
                keep = ~np.isnan(values)  # NaN: a missing sample, not written
            else:
                values = np.column_stack([_signal(r, signal) for r in runs])
                keep = ~np.isnan(values).any(axis=1)
            kept, values = grid[keep], values[keep]
            if self.samples_per_message > 1:
                stamps, data = self._blocks(msgtype, field_name, kept, values)
            elif msgtype == TEMPERATURE_MSGTYPE:
                stamps = kept
                data = [r.tobytes() for r in encode_temperatures(kept, values, run.channel)]
            else:
                stamps = kept
                rows = encode_joint_states(kept, self._names, field_name, values)
                data = [r.tobytes() for r in rows]
            all_stamps.append(np.asarray(stamps, dtype=np.int64))
            raws += data
            topic_of += [topic] * len(data)
        self._topic_of = topic_of
        stamps = np.concatenate(all_stamps) if all_stamps else np.empty(0, np.int64)
        return stamps, raws, np.argsort(stamps, kind="stable")

    def _blocks(
        self, msgtype: str, field_name: str, stamps: np.ndarray, values: np.ndarray
    ) -> tuple[list[int], list[bytes]]:
        """One signal of a slice in the block form of the node graph (B > 1)."""
        firsts: list[int] = []
        data: list[bytes] = []
        for start, stop in split_blocks(stamps.size, self.samples_per_message):
            first = int(stamps[start])
            if msgtype == TEMPERATURE_MSGTYPE:
                raw = temperature_cdr(first, float(values[start]), frame_id=self._names[0])
            else:
                part = {field_name: values[start:stop]}
                raw = encode_block(stamps[start:stop], self._names, part)
            firsts.append(first)
            data.append(bytes(raw))
        return firsts, data

    def close(self) -> None:
        """Finalize the bag (index, metadata.yaml).  Idempotent."""
        if self._rec is not None:
            self._rec.close()

    def abort(self) -> None:
        """Close and remove the bag (a failed run leaves no half-written bag)."""
        if self._rec is not None:
            self._rec.close()
            shutil.rmtree(self._rec.path, ignore_errors=True)


def write_run_bag(
    path: str | Path,
    run: RunData | Sequence[RunData],
    storage: str = "mcap",
    run_info: RunInfo | Mapping[str, Any] | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    samples_per_message: int = 1,
) -> RunInfo:
    """Write an offline run to a new bag (:class:`RunBagWriter`, in one slice).

    ``run`` may be one RunData per channel (same time grid): each message then holds
    every channel (``name`` = their channels), Temperature is channel 0's.  RunInfo
    (:func:`run_info_for`) is written first, at ``run.t0_ns``.  On any error, Ctrl-C
    included, the half-written bag is removed.  Returns the RunInfo written.
    """
    runs = [run] if isinstance(run, RunData) else list(run)
    writer = RunBagWriter(path, storage, namespace, samples_per_message)
    try:
        info = writer.open(runs, run_info)
        writer.write(runs)
    except BaseException:
        writer.abort()
        raise
    writer.close()
    return info


def _signal(run: RunData, signal: str) -> np.ndarray:
    values = getattr(run, signal)
    if values is None:
        raise ValueError(f"run: channel '{run.channel}' has no {signal}")
    return values


__all__ = ["CHUNK_BYTES", "RunBagWriter", "run_info_for", "write_run_bag"]
