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


@pytest.mark.parametrize("per_message", [1, 10])
def test_a_mcap_cut_at_half_gives_back_most_of_the_first_half(tmp_path, capsys, per_message):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    _simulate(whole, "mcap", per_message)
    _simulate(cut, "mcap", per_message)
    before = _series(whole)
    n = load_run(whole).time.size
    assert n == round(SECONDS * 1000)
    storage = cut / "cut.mcap"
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
