"""Issue 26 item 5: ``simulate`` streams.  The scenario is generated chunk by chunk and
every block carries its state on, so the chunks equal the whole run computed in one
array, sample for sample; the bag is written as the run goes, so memory does not grow
with the duration; a stop signal ends the run at the next chunk with the bag finalized
(exit 130)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest

from piezo_openloop.core.reference import (
    SCENARIO_TYPES,
    reference_chunks,
    reference_signal,
    sample_count,
    sample_times,
)
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_chunks, simulate_run, simulate_to_bag
from piezo_openloop.io import load_run

STAIRCASE = {
    "reference_generator": {
        "scenario": {
            "type": "staircase",
            "levels_m": [20e-6, 80e-6, 10e-6],
            "dwell_s": 0.3,
            "start_time_s": 0.05,
            "duration_s": 1.0,
        }
    }
}


@pytest.mark.parametrize("kind", [k for k in SCENARIO_TYPES if k != "csv"])
def test_reference_chunks_are_the_whole_reference(kind):
    scenario = {"type": kind, "duration_s": 3.0, "levels_m": [1e-6, 3e-6, 2e-6]}
    fs = 1000.0
    whole = reference_signal(scenario, sample_times(sample_count(scenario, fs), fs))
    for chunk in (1, 7, 1000, 4096):
        parts = list(reference_chunks(scenario, fs, chunk))
        assert [k0 for k0, _ in parts] == list(range(0, whole.size, chunk))
        np.testing.assert_array_equal(np.concatenate([p for _, p in parts]), whole)


@pytest.mark.parametrize("config", ["default", "gripper_two_finger"])
def test_chunked_simulation_equals_the_whole_array(config):
    """Every signal of every channel, chunks of 997 and 4096 samples against one array:
    the default configuration bit for bit; the gripper's cantilever channel (creep
    compensator at 10 kHz) to 1e-12 relative, the tolerance of test/ros/test_graph.py."""
    run = resolve_run(config, None, STAIRCASE)
    whole = [c for chunk in simulate_chunks(run, chunk=10**9) for c in chunk]
    channels = len(run["reference_generator"]["channels"])
    assert len(whole) == channels  # one chunk: the whole run in one array per channel
    for chunk in (997, 4096):
        parts = list(simulate_chunks(run, chunk=chunk))
        assert len(parts) == -(-whole[0].time.size // chunk)
        for c in range(channels):
            np.testing.assert_array_equal(np.concatenate([p[c].time for p in parts]), whole[c].time)
            for name, values in whole[c].signals().items():
                joined = np.concatenate([getattr(p[c], name) for p in parts])
                if config == "default":  # the default chain: bit for bit
                    np.testing.assert_array_equal(joined, values, err_msg=name)
                else:  # a vectorised block may differ in the last bit (block.py's contract)
                    np.testing.assert_allclose(joined, values, rtol=1e-12, atol=1e-18, err_msg=name)
    # the stages did something: this is not a pass-through chain
    assert not np.allclose(whole[0].voltage_command, whole[0].reference / 1.19e-6)
    np.testing.assert_array_equal(simulate_run(run).displacement, whole[0].displacement)


def _peak_bytes(tmp_path, name: str, duration_s: float) -> int:
    over = {"reference_generator": {"scenario": {"type": "sine", "duration_s": duration_s}}}
    over["*"] = {"sample_rate_hz": 1000.0}
    run = resolve_run("default", None, over)
    tracemalloc.start()
    try:
        result = simulate_to_bag(run, tmp_path / name, chunk=1000)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.samples == round(duration_s * 1000) and result.stopped_by is None
    assert load_run(tmp_path / name).time.size == result.samples
    return peak


def test_memory_does_not_grow_with_the_duration(tmp_path):
    _peak_bytes(tmp_path, "warm", 0.5)  # imports and the type store: once, not counted
    short = _peak_bytes(tmp_path, "short", 3.0)  # about 2 MB: one chunk and its messages
    long = _peak_bytes(tmp_path, "long", 24.0)  # 8 times as many samples
    # held whole, 24 s would be 17 MB of messages alone; the stream holds one chunk
    assert long < 1.2 * short, (short, long)
    assert long < 8e6, long


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_simulate_with_the_bag_finalized(tmp_path, sig):
    bag = tmp_path / "long"
    cmd = [sys.executable, "-m", "piezo_openloop.cli.main", "simulate", "--out", str(bag)]
    cmd += ["--set", "reference_generator:scenario.duration_s=1000000.0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        storage = bag / "long.mcap"
        deadline = time.monotonic() + 300.0  # a bound on the wait, not on the behaviour
        while proc.poll() is None and time.monotonic() < deadline:
            if storage.is_file() and storage.stat().st_size > 4 * 65536:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        os.kill(proc.pid, sig)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + sig, err
    assert f"interrupted ({sig.name})" in err and "bag finalized" in out, (out, err)
    data = load_run(bag)  # finalized: readable without reindex
    assert data.time.size > 100
    np.testing.assert_array_equal(data.stamp_ns - data.t0_ns, np.arange(data.time.size) * 10**6)


def test_the_pre_start_check_of_a_long_run_holds_no_more_than_its_bound():
    """``run``'s pre-start check of a 1e6 s scenario at 1 kHz (1e9 samples) evaluates at
    most CHECK_SAMPLES of them: its memory is that of a short run's check."""
    from piezo_openloop.graph.preflight import CHECK_SAMPLES, check_scenario

    def peak(duration_s: float) -> tuple[int, int]:
        over = {"reference_generator": {"scenario": {"type": "chirp", "duration_s": duration_s}}}
        gen = resolve_run("default", None, over)["reference_generator"]
        tracemalloc.start()
        try:
            n = check_scenario(gen)
            return n, tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    n_long, long = peak(1e6)
    n_short, short = peak(2.0 * CHECK_SAMPLES / 1000.0)
    assert n_long == 10**9 and n_short == 2 * CHECK_SAMPLES
    assert long < 2 * short, (short, long)
    assert long < 64 * CHECK_SAMPLES  # a few float arrays of CHECK_SAMPLES, not 8 GB


def test_run_accepts_a_scenario_of_any_length_the_generator_streams_it():
    """The generator node streams its scenario (core/stream.py): ``run``'s pre-start
    check accepts 1e9 samples, and the stream's memory does not grow with the run."""
    import tracemalloc

    from piezo_openloop.core.reference import reference_signal, sample_times
    from piezo_openloop.core.stream import ReferenceStream
    from piezo_openloop.graph.preflight import check_run
    from piezo_openloop.params.schema import subtree

    long = {"reference_generator": {"scenario": {"type": "sine", "duration_s": 1e6}}}
    run = resolve_run("default", None, long)
    check_run(run)  # accepted, no refusal
    scenario = subtree(run["reference_generator"], "scenario")

    def peak(duration_s: float) -> int:
        tracemalloc.start()
        try:
            stream = ReferenceStream({**scenario, "duration_s": duration_s}, 1000.0)
            for k in range(0, 20 * 2048, 100):  # messages of 100 samples
                stream.take(k, k + 100)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    peak(60.0)  # warm-up: imports, caches
    assert peak(1e6) < 2 * peak(60.0) + 65536
    stream = ReferenceStream(scenario, 1000.0)
    got = np.concatenate([stream.take(k, k + 700) for k in range(0, 7000, 700)])
    np.testing.assert_array_equal(got, reference_signal(scenario, sample_times(7000, 1000.0)))
