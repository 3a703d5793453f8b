"""The node graph over real DDS: real node processes, real bags, read back with rosbags.

- a run through the graph and the offline chain of the same configuration agree sample
  for sample (same stamps, values equal to 1e-12);
- no sample lost or reordered on any topic (lockstep at 1, 10 and 100 samples per
  message, 50 000 samples at 100; realtime at 250 Hz);
- bypassing every stage gives the open-loop baseline;
- the bag opens with rosbags' reader and holds the run-information record.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from piezo_openloop.core.creep import KelvinVoigtCreep, LinearCreepCompensator
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.io import SIGNALS, load_run, read_topic_series
from piezo_openloop.params.files import dump_params
from piezo_openloop.registry import STAGES, event_topics

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A non-trivial model for every stage, written as `identify` writes one."""
    pi = PrandtlIshlinskii(
        [0.0, 15.0, 30.0, 45.0, 60.0], [1.1e-6, 0.2e-6, 0.15e-6, 0.1e-6, 0.05e-6]
    )
    creep = KelvinVoigtCreep(1.0, [0.02, 0.015, 0.01], [0.5, 20.0, 600.0], sample_period=1e-3)
    path = tmp_path_factory.mktemp("model") / "model.yaml"
    dump_params(
        {
            "hysteresis": HysteresisCompensator(pi).to_params(),
            "creep": LinearCreepCompensator.from_model(creep).to_params(),
            "shaper": {"type": "zvd", "wn": 2 * math.pi * 180.0, "zeta": 0.04},
        },
        path,
    )
    return path


#: the staircase scenario (20, 60, 100, 40 um) at 0.5 s per level: steps up and down
STAIRCASE = {"dwell_s": 0.5, "duration_s": 2.1}
N_STAIRCASE = 2100


def _with_models(model_file: Path, overrides: dict) -> dict:
    out = dict(overrides)
    for stage in STAGES:
        out[stage] = {"model_file": str(model_file), **overrides.get(stage, {})}
    return out


def _run(piezo_graph, scenario: str, overrides: dict, **kw):
    """A finished run of the default configuration (the piezo_graph fixture of
    piezo_openloop.testing, the plugin users get)."""
    graph = piezo_graph.run("default", scenario, overrides, scenario_name=scenario, **kw)
    return graph.run, graph.result


def _assert_complete(bag: Path, n: int, fs: float, per_message: int = 1):
    """Every topic has the n samples of the run, in order, on the sample grid; after them
    only the driver's watchdog ramp (drive, displacement, temperature) may follow.
    Temperature has one sample per message (``per_message`` B): that of its first sample."""
    grid = None
    for name in SIGNALS:
        stamps, _ = read_topic_series(bag, f"/piezo/{name}")
        b = per_message if name == "temperature" else 1
        m = -(-n // b)
        d = np.diff(stamps)
        assert np.all(d > 0), f"{name}: samples out of order"
        assert np.all(d == round(b * 1e9 / fs)), f"{name}: a gap in the sample grid"
        ramp = name in ("drive_voltage", "displacement", "temperature")
        assert m <= stamps.size <= (m + 10 if ramp else m), f"{name}: {stamps.size} of {m}"
        grid = stamps[:n] if grid is None else grid
        np.testing.assert_array_equal(stamps[:m], grid[::b], err_msg=name)


@pytest.mark.parametrize("single_process", [False, True], ids=["processes", "one_process"])
def test_graph_and_offline_chain_agree_sample_for_sample(piezo_graph, request, single_process):
    """The default configuration (every stage on, the bimorph models), staircase, lockstep
    pacing, the default samples per message (10 at 1 kHz): the bag holds every sample on
    every topic, in order, and equals the offline chain.  Every node its own process: the
    run shared with test_bag_opens_with_rosbags... and the feedforward test
    (conftest.staircase_graph)."""
    if single_process:
        overrides = {"reference_generator": {"pacing": "lockstep", "scenario": STAIRCASE}}
        run, result = _run(piezo_graph, "staircase", overrides, single_process=True)
    else:
        run, result = request.getfixturevalue("staircase_graph")
    gen = run["reference_generator"]
    assert (gen["scenario.dwell_s"], gen["scenario.duration_s"]) == (0.5, 2.1)
    # lockstep on the simulator: no samples lost or reordered, none missing at the end
    _assert_complete(result.bag, N_STAIRCASE, 1000.0, run["recorder"]["samples_per_message"])
    # The driver's watchdog ramp to the safe state after the run adds drive samples
    # past the last reference stamp: the run proper is where the reference exists.
    graph = load_run(result.bag).drop_missing(("reference",))
    offline = simulate_run(run, t0_ns=graph.t0_ns)
    assert graph.time.size == offline.time.size == N_STAIRCASE
    np.testing.assert_array_equal(graph.time, offline.time)
    for name in SIGNALS:
        g, o = getattr(graph, name), getattr(offline, name)
        assert g is not None, f"{name} missing from the bag"
        np.testing.assert_allclose(g, o, rtol=1e-12, atol=1e-18, err_msg=name)
    # the stages did something: not a pass-through chain
    assert not np.allclose(graph.shaped_reference, graph.reference)
    assert not np.allclose(graph.creep_compensated_reference, graph.shaped_reference)


#: (samples per message, scenario file, its overrides, samples, lockstep window): the
#: staircase of steps up and down at B = 10; 50 000 samples (a 50 s triangle) at B = 100
#: with ten messages in flight, the long lossless lockstep run
BLOCK_RUNS = {
    "10": (10, "staircase", STAIRCASE, N_STAIRCASE, 50),
    "100-50000": (
        100,
        "default",
        {"type": "triangle", "amplitude_m": 100e-6, "frequency_hz": 0.1, "duration_s": 50.0},
        50000,
        1000,
    ),
}


@pytest.mark.parametrize("case", list(BLOCK_RUNS))
def test_graph_in_blocks_agrees_with_the_offline_chain(piezo_graph, model_file, case):
    """samples_per_message B: B samples per JointTrajectory on every chain topic, each
    stage's process() on the block; the same samples as the offline chain, none lost or
    reordered (also over 50 000 samples in lockstep)."""
    from rosbags.rosbag2 import Reader

    per_message, scenario_file, scenario, n, window = BLOCK_RUNS[case]
    gen = {"pacing": "lockstep", "window": window, "scenario": scenario}
    overrides = _with_models(
        model_file,
        {
            "*": {"samples_per_message": per_message},
            "reference_generator": gen,
            # wall-clock watchdog: no mid-run ramp on a loaded machine (see test_channels_graph)
            "actuator_driver": {"watchdog_timeout_s": 20.0},
        },
    )
    run, result = _run(piezo_graph, scenario_file, overrides)
    _assert_complete(result.bag, n, 1000.0, per_message)
    graph = load_run(result.bag).drop_missing(("reference",))
    offline = simulate_run(run, t0_ns=graph.t0_ns)
    assert graph.time.size == offline.time.size == n
    np.testing.assert_array_equal(graph.time, offline.time)
    for name in SIGNALS:
        if name != "temperature":
            np.testing.assert_allclose(
                getattr(graph, name), getattr(offline, name), rtol=1e-12, atol=1e-18, err_msg=name
            )
    # one temperature per message: that of its first sample, held over the message
    first = np.repeat(np.arange(0, n, per_message), per_message)[:n]
    np.testing.assert_allclose(graph.temperature, offline.temperature[first], rtol=1e-12)
    assert not np.allclose(graph.creep_compensated_reference, graph.shaped_reference)
    with Reader(result.bag) as reader:
        ref = reader.topics["/piezo/reference"]
        assert ref.msgtype == "trajectory_msgs/msg/JointTrajectory"
        assert ref.msgcount == -(-n // per_message)


def test_realtime_250hz_loses_nothing(piezo_graph, model_file):
    """Realtime pacing (the generator on a timer, nothing waits for the chain): 500
    samples (2 s) at 250 Hz, every one on every topic in order.  What can lose a sample
    here is the start (subscriptions that match after the first samples: transient local)
    and the end (samples in flight when the nodes stop: flushed), both in any run length
    (runs of 6 s and 20 s lost nothing either); the 10 000-sample history is never near
    full in real time at 250 Hz."""
    overrides = {
        "*": {"sample_rate_hz": 250.0},
        "reference_generator": {
            "pacing": "realtime",
            "scenario": {
                "type": "sine",
                "amplitude_m": 60e-6,
                "frequency_hz": 1.0,
                "duration_s": 2.0,
            },
        },
    }
    overrides = _with_models(model_file, overrides)
    # a mode the 250 Hz grid can represent (inline parameters override the model file)
    overrides["input_shaper"]["shaper"] = {"wn": 2 * math.pi * 40.0}
    run, result = _run(piezo_graph, "default", overrides)
    _assert_complete(result.bag, 500, 250.0, run["recorder"]["samples_per_message"])
    # realtime pacing keeps the configured watchdog (only lockstep on the simulator waits)
    snapshot = yaml.safe_load(load_run(result.bag).run_info["config_yaml"])
    driver = snapshot["/**/actuator_driver"]["ros__parameters"]
    assert driver["watchdog_timeout_s"] == run["actuator_driver"]["watchdog_timeout_s"] == 1.0


def test_bypassing_every_stage_is_the_open_loop_baseline(piezo_graph):
    """Every node in one process (what this asserts, each bypassed stage's pass-through
    and the run-information record, does not depend on the process layout; one process
    costs half the start-up of seven)."""
    off = {"enabled": False}
    overrides = {s: off for s in STAGES}
    # the default 60 um step, 0.5 s of it: the stages pass every sample through
    overrides["reference_generator"] = {"pacing": "lockstep", "scenario": {"duration_s": 0.5}}
    run, result = _run(piezo_graph, "default", overrides, single_process=True)
    data = load_run(result.bag)
    assert data.time.size == 500
    k = run["hysteresis_inverse"]["static_gain_m_per_v"]
    np.testing.assert_array_equal(data.shaped_reference, data.reference)
    np.testing.assert_array_equal(data.creep_compensated_reference, data.reference)
    np.testing.assert_allclose(data.voltage_command, data.reference / k, rtol=1e-15)
    info = data.run_info
    assert info["stage_names"] == ["input_shaper", "creep_compensator", "hysteresis_inverse"]
    assert info["stage_enabled"] == [False, False, False]


def test_bag_opens_with_rosbags_and_says_how_it_was_made(staircase_graph):
    """A sqlite3 bag (the shared run of conftest.staircase_graph)."""
    from rosbags.rosbag2 import Reader

    _, result = staircase_graph
    assert [p.suffix for p in result.bag.iterdir() if p.suffix != ".yaml"] == [".db3"]
    with Reader(result.bag) as reader:
        topics = set(reader.topics)
        assert "/piezo/run_info" in topics and "/piezo/displacement" in topics
        # the nodes' event topics, from the registry: no trip in this run, only the
        # driver's end of the run (docs/interfaces.md "End of stream") between the
        # lifecycle transitions `run` drove (docs/interfaces.md "Actuator driver:
        # lifecycle"): activate before the first sample, deactivate and shutdown after
        # the end-of-run ramp (nothing left to ramp: 0 samples)
        for rel, msgtype in event_topics().items():
            assert reader.topics[f"/piezo/{rel}"].msgtype == msgtype
        events = [
            json.loads(raw[8 : 7 + int.from_bytes(raw[4:8], "little")].decode())
            for conn, _, raw in reader.messages()
            if conn.topic == "/piezo/driver_event"
        ]
        assert [e["event"] for e in events] == ["activate", "end_of_run", "deactivate", "shutdown"]
        assert events[2]["ramp_samples"] == events[3]["ramp_samples"] == 0
        assert reader.topics["/piezo/run_info"].msgcount == 1
    assert result.statuses["lifecycle_manager"] == 0
    manager_log = (result.log_dir / "lifecycle_manager.log").read_text()
    assert "/piezo/actuator_driver is deactivated and finalized" in manager_log
    info = load_run(result.bag).run_info
    assert info["package_version"]
    assert info["scenario"] == "staircase"
    assert "/**/plant_simulator" in info["config_yaml"]
    assert info["sample_rate_hz"] == 1000.0
    # lockstep on the simulated plant: the snapshot shows the driver's watchdog raised to
    # the generator's completion timeout (docs/interfaces.md), hence no watchdog ramp;
    # the drive ends with the end-of-run ramp (here one sample), which load_run leaves out
    snapshot = yaml.safe_load(info["config_yaml"])
    driver = snapshot["/**/actuator_driver"]["ros__parameters"]
    generator = snapshot["/**/reference_generator"]["ros__parameters"]
    assert driver["watchdog_timeout_s"] == generator["completion_timeout_s"] == 20.0
    stamps, _ = read_topic_series(result.bag, "/piezo/drive_voltage")
    ramp = load_run(result.bag).end_of_run_samples
    assert ramp >= 1 and stamps.size == N_STAIRCASE + ramp
    assert load_run(result.bag).time.size == N_STAIRCASE


def test_closed_loop_pi_graph_agrees_with_the_offline_loop(piezo_graph):
    """config/closed_loop_pi.yaml: pi_controller in place of the three stages."""
    # 500 samples at 10 kHz: the loop is within 1 um of the step from 0.025 s on
    scenario = {"type": "step", "amplitude_m": 70e-6, "start_time_s": 0.01, "duration_s": 0.05}
    run = resolve_run("closed_loop_pi", None, {"reference_generator": {"scenario": scenario}})
    assert "pi_controller" in run and "input_shaper" not in run
    finished = piezo_graph.run(run=run)
    finished.assert_matches_offline(("voltage_command", "drive_voltage", "displacement"))
    graph = finished.data()
    assert graph.shaped_reference is None
    assert abs(graph.displacement[-1] - 70e-6) < 1e-6  # the loop holds the step
