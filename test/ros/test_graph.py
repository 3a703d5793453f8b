"""The node graph over real DDS: real node processes, real bags, read back with rosbags.

- a run through the graph and the offline chain of the same configuration agree sample
  for sample (same stamps, values equal to 1e-12);
- no sample lost or reordered on any topic (realtime 20 s at 250 Hz; lockstep 50 000);
- bypassing every stage gives the open-loop baseline;
- the bag opens with rosbags' reader and holds the run-information record.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.core.creep import KelvinVoigtCreep, LinearCreepCompensator
from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.io import SIGNALS, load_run, read_topic_series
from piezo_openloop.params.files import dump_params
from piezo_openloop.registry import STAGES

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


def _with_models(model_file: Path, overrides: dict) -> dict:
    out = dict(overrides)
    for stage in STAGES:
        out[stage] = {"model_file": str(model_file), **overrides.get(stage, {})}
    return out


def _run(tmp_path: Path, scenario: str, overrides: dict, **kw):
    run = resolve_run("default", scenario, overrides)
    result = run_graph(run, tmp_path / "bag", scenario_name=scenario, **kw)
    return run, result


@pytest.mark.parametrize("single_process", [False, True], ids=["processes", "one_process"])
def test_graph_and_offline_chain_agree_sample_for_sample(
    tmp_path, ros_env, model_file, single_process
):
    overrides = _with_models(model_file, {"reference_generator": {"pacing": "lockstep"}})
    run, result = _run(tmp_path, "staircase", overrides, single_process=single_process)
    # The driver's watchdog ramp to the safe state after the run adds drive samples
    # past the last reference stamp: the run proper is where the reference exists.
    graph = load_run(result.bag).drop_missing(("reference",))
    offline = simulate_run(run, t0_ns=graph.t0_ns)
    assert graph.time.size == offline.time.size == 4100
    np.testing.assert_array_equal(graph.time, offline.time)
    for name in SIGNALS:
        g, o = getattr(graph, name), getattr(offline, name)
        assert g is not None, f"{name} missing from the bag"
        np.testing.assert_allclose(g, o, rtol=1e-12, atol=1e-18, err_msg=name)
    # the stages did something: not a pass-through chain
    assert not np.allclose(graph.shaped_reference, graph.reference)
    assert not np.allclose(graph.creep_compensated_reference, graph.shaped_reference)


@pytest.mark.parametrize("per_message", [10, 100])
def test_graph_in_blocks_agrees_with_the_offline_chain(tmp_path, ros_env, model_file, per_message):
    """samples_per_message B: B samples per JointTrajectory on every chain topic, each
    stage's process() on the block; the same samples as the offline chain."""
    from rosbags.rosbag2 import Reader

    overrides = _with_models(
        model_file,
        {
            "*": {"samples_per_message": per_message},
            "reference_generator": {"pacing": "lockstep"},
            # wall-clock watchdog: no mid-run ramp on a loaded machine (see test_channels_graph)
            "actuator_driver": {"watchdog_timeout_s": 20.0},
        },
    )
    run, result = _run(tmp_path, "staircase", overrides)
    graph = load_run(result.bag).drop_missing(("reference",))
    offline = simulate_run(run, t0_ns=graph.t0_ns)
    assert graph.time.size == offline.time.size == 4100
    np.testing.assert_array_equal(graph.time, offline.time)
    for name in SIGNALS:
        if name != "temperature":
            np.testing.assert_allclose(
                getattr(graph, name), getattr(offline, name), rtol=1e-12, atol=1e-18, err_msg=name
            )
    # one temperature per message: that of its first sample, held over the message
    first = np.repeat(np.arange(0, 4100, per_message), per_message)[:4100]
    np.testing.assert_allclose(graph.temperature, offline.temperature[first], rtol=1e-12)
    assert not np.allclose(graph.creep_compensated_reference, graph.shaped_reference)
    with Reader(result.bag) as reader:
        ref = reader.topics["/piezo/reference"]
        assert ref.msgtype == "trajectory_msgs/msg/JointTrajectory"
        assert ref.msgcount == -(-4100 // per_message)


def _assert_complete(bag: Path, n: int, fs: float):
    """Every topic has the n samples of the run, in order, on the sample grid; after them
    only the driver's watchdog ramp (drive, displacement, temperature) may follow."""
    grid = None
    for name in SIGNALS:
        stamps, _ = read_topic_series(bag, f"/piezo/{name}")
        d = np.diff(stamps)
        assert np.all(d > 0), f"{name}: samples out of order"
        assert np.all(d == round(1e9 / fs)), f"{name}: a gap in the sample grid"
        ramp = name in ("drive_voltage", "displacement", "temperature")
        assert n <= stamps.size <= (n + 10 if ramp else n), f"{name}: {stamps.size} of {n}"
        grid = stamps[:n] if grid is None else grid
        np.testing.assert_array_equal(stamps[:n], grid, err_msg=name)


def test_realtime_250hz_20s_loses_nothing(tmp_path, ros_env, model_file):
    overrides = {
        "*": {"sample_rate_hz": 250.0},
        "reference_generator": {
            "pacing": "realtime",
            "scenario": {
                "type": "sine",
                "amplitude_m": 60e-6,
                "frequency_hz": 1.0,
                "duration_s": 20.0,
            },
        },
    }
    overrides = _with_models(model_file, overrides)
    # a mode the 250 Hz grid can represent (inline parameters override the model file)
    overrides["input_shaper"]["shaper"] = {"wn": 2 * math.pi * 40.0}
    _, result = _run(tmp_path, "default", overrides)
    _assert_complete(result.bag, 5000, 250.0)


@pytest.mark.slow
def test_lockstep_50000_samples_loses_nothing(tmp_path, ros_env, model_file):
    overrides = {
        "reference_generator": {
            "pacing": "lockstep",
            "window": 50,
            "scenario": {
                "type": "triangle",
                "amplitude_m": 100e-6,
                "frequency_hz": 0.1,
                "duration_s": 50.0,
            },
        },
    }
    _, result = _run(tmp_path, "default", _with_models(model_file, overrides))
    _assert_complete(result.bag, 50000, 1000.0)


def test_bypassing_every_stage_is_the_open_loop_baseline(tmp_path, ros_env):
    off = {"enabled": False}
    overrides = {s: off for s in STAGES}
    overrides["reference_generator"] = {"pacing": "lockstep"}
    run, result = _run(tmp_path, "default", overrides)
    data = load_run(result.bag)
    k = run["hysteresis_inverse"]["static_gain_m_per_v"]
    np.testing.assert_array_equal(data.shaped_reference, data.reference)
    np.testing.assert_array_equal(data.creep_compensated_reference, data.reference)
    np.testing.assert_allclose(data.voltage_command, data.reference / k, rtol=1e-15)
    info = data.run_info
    assert info["stage_names"] == ["input_shaper", "creep_compensator", "hysteresis_inverse"]
    assert info["stage_enabled"] == [False, False, False]


def test_bag_opens_with_rosbags_and_says_how_it_was_made(tmp_path, ros_env, model_file):
    from rosbags.rosbag2 import Reader

    overrides = _with_models(model_file, {"reference_generator": {"pacing": "lockstep"}})
    _, result = _run(tmp_path, "default", overrides, storage="sqlite3")
    with Reader(result.bag) as reader:
        topics = set(reader.topics)
        assert "/piezo/run_info" in topics and "/piezo/displacement" in topics
        assert reader.topics["/piezo/run_info"].msgcount == 1
    info = load_run(result.bag).run_info
    assert info["package_version"]
    assert info["scenario"] == "default"
    assert "/**/plant_simulator" in info["config_yaml"]
    assert info["sample_rate_hz"] == 1000.0


def test_closed_loop_pi_graph_agrees_with_the_offline_loop(tmp_path, ros_env):
    """config/closed_loop_pi.yaml: pi_controller in place of the three stages."""
    scenario = {"type": "step", "amplitude_m": 70e-6, "start_time_s": 0.01, "duration_s": 0.1}
    run = resolve_run("closed_loop_pi", None, {"reference_generator": {"scenario": scenario}})
    assert "pi_controller" in run and "input_shaper" not in run
    result = run_graph(run, tmp_path / "bag")
    graph = load_run(result.bag).drop_missing(("reference",))
    offline = simulate_run(run, t0_ns=graph.t0_ns)
    np.testing.assert_array_equal(graph.time, offline.time)
    for name in ("voltage_command", "drive_voltage", "displacement"):
        np.testing.assert_allclose(
            getattr(graph, name), getattr(offline, name), rtol=1e-12, atol=1e-18, err_msg=name
        )
    assert graph.shaped_reference is None
    assert abs(graph.displacement[-1] - 70e-6) < 1e-6  # the loop holds the step
