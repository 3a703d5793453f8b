"""Issue 26 item 7: a bag from ``simulate`` is written in time order and small chunks,
so a storage file cut at 50 % gives back, through ``piezo-openloop reindex``, all but its
last chunk: for every topic a prefix of the run's messages, most of the first half."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.io import load_run, read_topic_series
from piezo_openloop.io.bag import run_topics

SECONDS = 3.0  # at 1 kHz: 3000 samples, about 2 MB, about 30 chunks
TOPICS = [t for t in run_topics() if not t.endswith("run_info")]


def _simulate(bag, storage: str, per_message: int = 1) -> None:
    args = ["simulate", "--out", str(bag), "--storage", storage]
    args += ["--set", f"reference_generator:scenario.duration_s={SECONDS}"]
    args += ["--set", f"*:samples_per_message={per_message}"]
    assert main(args) == 0


def _series(bag) -> dict[str, np.ndarray]:
    return {t: read_topic_series(bag, t)[0] for t in TOPICS}


@pytest.mark.parametrize(
    ("storage_kind", "per_message"), [("mcap", 1), ("mcap", 10), ("sqlite3", 1), ("sqlite3", 10)]
)
def test_a_bag_cut_at_half_gives_back_most_of_the_first_half(
    tmp_path, capsys, storage_kind, per_message
):
    """mcap: every complete chunk; sqlite3 (which SQLite no longer opens once cut): the
    rows of every complete page (io/sqlite_pages.py), up to the first missing one."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    _simulate(whole, storage_kind, per_message)
    _simulate(cut, storage_kind, per_message)
    before = _series(whole)
    n = load_run(whole).time.size
    assert n == round(SECONDS * 1000)
    storage = cut / ("cut.mcap" if storage_kind == "mcap" else "cut.db3")
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    (cut / "metadata.yaml").unlink()  # as a killed process leaves it
    capsys.readouterr()
    assert main(["reindex", str(cut)]) == 0
    assert "reindexed" in capsys.readouterr().out
    after = _series(cut)
    for topic in TOPICS:
        got, all_ = after[topic], before[topic]
        # a prefix of the run's messages on every topic, in order
        np.testing.assert_array_equal(got, all_[: got.size], err_msg=topic)
        # most of the first half: at most one 64 kB chunk (about 90 samples) is lost
        assert got.size >= 0.8 * all_.size / 2, (topic, got.size, all_.size)
        assert got.size <= 0.55 * all_.size, (topic, got.size, all_.size)
    recovered = load_run(cut)
    assert 0.4 * n <= recovered.time.size <= 0.55 * n


def test_sqlite3_rows_on_overflow_pages_are_recovered(tmp_path, capsys):
    """B = 1000: each message (about 50 kB) spans a chain of overflow pages; a cut one
    is dropped, the ones before it come back whole."""
    whole = tmp_path / "whole"
    args = ["simulate", "--out", str(whole), "--storage", "sqlite3"]
    args += ["--set", "reference_generator:scenario.duration_s=20.0"]
    args += ["--set", "*:samples_per_message=1000"]
    assert main(args) == 0
    before = _series(whole)
    storage = whole / "whole.db3"
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    (whole / "metadata.yaml").unlink()
    assert main(["reindex", str(whole)]) == 0
    capsys.readouterr()
    after = _series(whole)
    for topic in TOPICS:
        got, all_ = after[topic], before[topic]
        np.testing.assert_array_equal(got, all_[: got.size], err_msg=topic)
        assert got.size >= 0.3 * all_.size, (topic, got.size, all_.size)
