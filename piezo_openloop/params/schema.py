"""Parameter schema of every node: one table, used by the nodes (ROS 2 descriptors) and
by the offline tools (validation of the same YAML files).  No ROS import here.

A :class:`ParamSpec` gives a parameter's type, default, range and whether it is a
read-only hardware limit.  The node registry (:mod:`piezo_openloop.registry`) gives each
node its list; :func:`validate_params` checks a flat {name: value} mapping against it and
raises :class:`~piezo_openloop.params.files.ParamsError` naming the
parameter at fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from piezo_openloop.core.pi_design import THESIS_DESIGN2_GAINS
from piezo_openloop.core.reference import SCENARIO_DEFAULTS, SCENARIO_TYPES
from piezo_openloop.params.files import ParamsError, flatten, unflatten
from piezo_openloop.params.streaming import resolve_auto
from piezo_openloop.signals import SIGNALS


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.  ``kind`` is bool | int | float | str | float[] | str[]."""

    name: str
    kind: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


def _f(name, default, desc, lo=None, hi=None, ro=False) -> ParamSpec:
    return ParamSpec(name, "float", float(default), desc, lo, hi, (), ro)


def _i(name, default, desc, lo=None, hi=None, ro=False) -> ParamSpec:
    return ParamSpec(name, "int", int(default), desc, lo, hi, (), ro)


def _s(name, default, desc, choices=(), ro=False) -> ParamSpec:
    return ParamSpec(name, "str", str(default), desc, None, None, tuple(choices), ro)


def _b(name, default, desc, ro=False) -> ParamSpec:
    return ParamSpec(name, "bool", bool(default), desc, read_only=ro)


COMMON = [
    ParamSpec("channels", "str[]", ["tip"], "actuator channel names, one per JointState entry"),
    _f("sample_rate_hz", 1000.0, "sample rate of the run (Hz)", 1.0, 100000.0, ro=True),
    _i(
        "samples_per_message",
        0,
        "B samples per message on every chain topic: 0 = chosen from the sample rate "
        "(10 ms of samples: 10 at 1 kHz, 100 at 10 kHz), 1 = one JointState per "
        "sample, B > 1 = a JointTrajectory of B points",
        0,
        10000,
    ),
    _s(
        "upstream_node",
        "",
        "nodes accepted as publishers on this node's inputs besides the graph's own "
        "(comma-separated, e.g. a lab's sensor driver /lab/sensor; a name without '/' is "
        "in the node's namespace); '*' accepts any publisher (the foreign-publisher "
        "guard off)",
    ),
]


INPUT_QOS = _s(
    "input_qos",
    "lossless",
    "QoS of the subscriptions to reference/displacement/temperature: lossless (reliable, "
    "transient local: this package's own publishers, nothing lost), reliable (reliable, "
    "volatile: publishers with the default QoS), sensor_data (best effort: any publisher, "
    "e.g. a sensor driver with the sensor-data QoS; samples may be lost)",
    ("lossless", "reliable", "sensor_data"),
)

STAGE = [
    _b("enabled", True, "false: pass samples through unchanged (bypass)"),
    _s(
        "model_file", "", "model YAML written by `piezo-openloop identify` ('' = inline parameters)"
    ),
    ParamSpec(
        "channel_model_files",
        "str[]",
        [""],
        "one model file per channel (each its own actuator); [''] = model_file for every channel",
    ),
]

REFERENCE_GENERATOR = [
    *COMMON,
    INPUT_QOS,
    _s(
        "pacing",
        "realtime",
        "realtime: timer at the sample rate; lockstep: paced by displacement",
        ("realtime", "lockstep"),
    ),
    _i(
        "window",
        0,
        "lockstep: samples in flight at most; 0 = 10 messages (10 B, at least 50)",
        0,
        1000000,
    ),
    _f("start_delay_s", 0.0, "wait before the first sample (s)", 0.0, 3600.0),
    _i("wait_for_subscribers", 1, "publish only once this many subscribers match", 0, 100),
    _f(
        "settle_s",
        0.5,
        "after the subscribers match, wait this long before the first sample (s)",
        0.0,
        60.0,
    ),
    _i("t_start_ns", 0, "stamp of sample 0 (ns); 0 = the node clock at the start", 0, 2**62),
    _b("wait_for_displacement", True, "finish only when every sample came back as displacement"),
    _f(
        "completion_timeout_s", 20.0, "give up waiting for displacement after this (s)", 0.0, 3600.0
    ),
    _s(
        "graph",
        "open_loop",
        "the graph whose every node must be up, and every signal matched, before the first "
        "sample (the registry's graphs)",
        ("open_loop", "closed_loop"),
    ),
    _f(
        "start_timeout_s",
        120.0,
        "give up waiting for the graph before the first sample after this (s)",
        0.1,
        3600.0,
    ),
    _f(
        "max_lag_s",
        5.0,
        "realtime: stop the run when displacement lags real time by more (s), 0 = off; "
        "below what the chain buffers (10000 messages)",
        0.0,
        3600.0,
    ),
    _s("scenario.type", SCENARIO_DEFAULTS["type"], "trajectory", SCENARIO_TYPES),
    _f("scenario.duration_s", SCENARIO_DEFAULTS["duration_s"], "run length (s)", 1e-3, 1e6),
    _f("scenario.amplitude_m", SCENARIO_DEFAULTS["amplitude_m"], "peak excursion (m)", -1e-2, 1e-2),
    _f("scenario.offset_m", SCENARIO_DEFAULTS["offset_m"], "initial value (m)", -1e-2, 1e-2),
    _f("scenario.frequency_hz", SCENARIO_DEFAULTS["frequency_hz"], "triangle/sine (Hz)", 1e-6, 5e4),
    _f(
        "scenario.start_time_s", SCENARIO_DEFAULTS["start_time_s"], "excitation start (s)", 0.0, 1e6
    ),
    ParamSpec(
        "scenario.levels_m",
        "float[]",
        SCENARIO_DEFAULTS["levels_m"],
        "staircase / piecewise_linear levels (m)",
    ),
    _f("scenario.dwell_s", SCENARIO_DEFAULTS["dwell_s"], "staircase dwell (s)", 1e-6, 1e6),
    ParamSpec(
        "scenario.times_s",
        "float[]",
        SCENARIO_DEFAULTS["times_s"],
        "piecewise_linear times from start_time_s (s)",
    ),
    ParamSpec(
        "scenario.frequencies_hz",
        "float[]",
        SCENARIO_DEFAULTS["frequencies_hz"],
        "multisine components (Hz)",
    ),
    _f("scenario.f_start_hz", SCENARIO_DEFAULTS["f_start_hz"], "chirp start (Hz)", 1e-6, 5e4),
    _f("scenario.f_end_hz", SCENARIO_DEFAULTS["f_end_hz"], "chirp end (Hz)", 1e-6, 5e4),
    _s("scenario.file", SCENARIO_DEFAULTS["file"], "csv: the CSV to play (time + column)"),
    _s("scenario.column", SCENARIO_DEFAULTS["column"], "csv: the column to play"),
    _f("scenario.scale", SCENARIO_DEFAULTS["scale"], "csv: factor on the column", -1e6, 1e6),
]

INPUT_SHAPER = [
    *COMMON,
    *STAGE,
    INPUT_QOS,
]  # the shaper design: shaper.* (core.shaping.shaper_from_params)

CREEP_COMPENSATOR = [*COMMON, *STAGE]
HYSTERESIS_INVERSE = [
    *COMMON,
    *STAGE,
    _f("static_gain_m_per_v", 120e-6 / 90.0, "bypassed: V = y / static_gain (m/V)", 1e-12, 1.0),
]

ACTUATOR_DRIVER = [
    *COMMON,
    _f("limits.v_min", 0.0, "lowest output voltage (V), hardware limit", -1000.0, 1000.0, ro=True),
    _f(
        "limits.v_max", 90.0, "highest output voltage (V), hardware limit", -1000.0, 1000.0, ro=True
    ),
    _f(
        "limits.slew_rate_v_per_s",
        1.0e5,
        "slew-rate limit (V/s), hardware limit",
        1e-3,
        1e9,
        ro=True,
    ),
    # On by default (issue 15): an oscillation above 100 Hz and 20 V amplitude (40 V peak
    # to peak) is held at its centre, so a full-range square wave near a mode (bimorph
    # 500 Hz, cantilever 477 Hz, thesis bender 814 Hz) never reaches the actuator, while
    # the chain's shaped steps (monotonic) and slow sweeps pass (docs/models.md s.5).
    _f(
        "limits.max_frequency_hz",
        100.0,
        "frequency guard (Hz), 0 = off",
        0.0,
        1e6,
        ro=True,
    ),
    _f(
        "limits.max_amplitude_v",
        20.0,
        "amplitude above which the guard acts (V), 0 = off",
        0.0,
        1000.0,
        ro=True,
    ),
    _f("limits.safe_voltage", 0.0, "voltage of the safe state (V)", -1000.0, 1000.0, ro=True),
    _f(
        "watchdog_timeout_s",
        1.0,
        "no input for this long (wall time) -> ramp to the safe state (s), 0 = off",
        0.0,
        3600.0,
    ),
    # docs/models.md s.1 "Soft start": a chain output that starts away from rest is
    # ramped to at the full range per soft_start_s (at 1 kHz and 180 V, 1.8 V a sample),
    # one that starts at rest is not touched.
    _f(
        "soft_start_s",
        0.1,
        "soft start from rest: the drive moves at most the full range (v_max - v_min) "
        "per soft_start_s until it first reaches the chain's output (s), 0 = off",
        0.0,
        3600.0,
    ),
    # issue 25 item 6, docs/interfaces.md "Actuator driver: lifecycle"
    _b(
        "autostart",
        True,
        "true: configure and activate at start; false: wait unconfigured for a "
        "lifecycle manager (change_state service)",
    ),
]

PLANT_SIMULATOR = [
    *COMMON,
    _s("preset", "bimorph", "plant preset name (config/plants/NAME.yaml) or a path"),
    ParamSpec(
        "channel_presets",
        "str[]",
        [""],
        "one plant preset per channel (name or path); [''] = preset for every channel",
    ),
    _i("seed", 0, "noise seed (same seed, same output)", 0, 2**31 - 1),
    _b("publish_velocity", False, "fill JointState.velocity (m/s)"),
]

#: The recorder's: by default each subscription follows the offers of the topic's
#: publishers, as ``ros2 bag record`` does (nodes/recorder.py); set, it is INPUT_QOS's.
RECORDER_INPUT_QOS = _s(
    "input_qos",
    "adapt",
    "QoS of the recorder's subscriptions: adapt (each topic subscribed once its publishers "
    "are discovered, RELIABLE only if all offer it, TRANSIENT_LOCAL only if all offer it, "
    "as ros2 bag record does), or as the other nodes: lossless, reliable, sensor_data for "
    "reference/displacement/temperature and the package's QoS for the others",
    ("adapt", *INPUT_QOS.choices),
)

RECORDER = [
    *COMMON,
    RECORDER_INPUT_QOS,
    _s("bag_path", "", "output bag directory ('' = bags/run_<time>)"),
    _s("storage", "mcap", "rosbag2 storage", ("mcap", "sqlite3")),
    _s("config_snapshot", "", "run configuration as YAML text, stored in the run-info record"),
    _s("scenario_name", "", "scenario name, stored in the run-info record"),
    _s("plant_preset", "", "plant preset name, stored in the run-info record ('' = hardware)"),
    ParamSpec(
        "topics",
        "str[]",
        list(SIGNALS),
        "topics to record (relative names)",
    ),
]


#: What a lab sets for its own hardware, per node ("*": every node, the ``/**`` section):
#: ``config/lab_template.yaml`` names each one, commented (test/test_lab_template.py);
#: everything else keeps its default.  The driver's limits, watchdog and soft start; the
#: rate, channels and block size of the DAQ; the QoS and the node name
#: (``upstream_node``) of the lab's sensor for the nodes that subscribe ``displacement``;
#: the stages' models once identified.
LAB_PARAMETERS: dict[str, tuple[str, ...]] = {
    "*": ("channels", "sample_rate_hz", "samples_per_message"),
    "actuator_driver": (
        "limits.v_min",
        "limits.v_max",
        "limits.slew_rate_v_per_s",
        "limits.max_frequency_hz",
        "limits.max_amplitude_v",
        "limits.safe_voltage",
        "watchdog_timeout_s",
        "soft_start_s",
    ),
    "reference_generator": ("pacing", "input_qos", "upstream_node"),
    "recorder": ("input_qos", "upstream_node"),
    "input_shaper": ("enabled", "model_file"),
    "creep_compensator": ("enabled", "model_file"),
    "hysteresis_inverse": ("enabled", "model_file", "static_gain_m_per_v"),
}


# The thesis's closed-loop PI baseline (piezo_openloop.graph.closed_loop), in place of the
# three compensator stages.
def _float(name: str, default: float, desc: str, lo: float, hi: float) -> ParamSpec:
    return ParamSpec(name, "float", float(default), desc, lo, hi)


PI_CONTROLLER: list[ParamSpec] = [
    *COMMON,
    INPUT_QOS,
    _float("kp", THESIS_DESIGN2_GAINS[0], "proportional gain Kp (V/m)", 0.0, 1e12),
    _float("ki", THESIS_DESIGN2_GAINS[1], "integral gain Ki (V/(m s))", 0.0, 1e15),
    _float(
        "feedforward_gain",
        0.0,
        "feedforward V* = gain * r (V/m); thesis eq. 3.28: k/alpha = 5.307e5",
        -1e12,
        1e12,
    ),
    _float("u_min", 0.0, "lowest output (V): the driver's limits.v_min", -1000.0, 1000.0),
    _float("u_max", 150.0, "highest output (V): the driver's limits.v_max", -1000.0, 1000.0),
    ParamSpec("anti_windup", "bool", True, "hold the integral while the output saturates"),
    ParamSpec(
        "pairing",
        "str",
        "lockstep",
        "lockstep: reference k waits for the displacement of sample k-1 (the offline loop "
        "sample for sample); latest: use the newest displacement on arrival (realtime)",
        choices=("lockstep", "latest"),
    ),
    _float(
        "initial_measurement_m",
        0.0,
        "displacement assumed before the first one arrives (m)",
        -1e-2,
        1e-2,
    ),
]


#: rclpy's clock parameter, on every node.  Read-only and false: the nodes pace their
#: timers and stamp samples by the system clock, never a /clock topic.
USE_SIM_TIME = "use_sim_time"


def check_use_sim_time(value: Any) -> None:
    """``use_sim_time`` may only be false (a ParamsError naming it otherwise)."""
    if value is not False and value is not None:
        raise ParamsError(
            f"parameter '{USE_SIM_TIME}': {value!r} is not supported, only false (the nodes "
            "pace and stamp by the system clock; docs/interfaces.md 'Node parameters')"
        )


def check_value(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` coerced to the spec's type, or raise ParamsError naming it."""
    name = spec.name
    kind = spec.kind
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParamsError(f"parameter '{name}': expected true/false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ParamsError(f"parameter '{name}': expected a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise ParamsError(f"parameter '{name}': '{value}' is not one of {list(spec.choices)}")
        return value
    if kind in ("float[]", "str[]"):
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise ParamsError(f"parameter '{name}': expected a list, got {value!r}")
        if kind == "str[]":
            if not all(isinstance(v, str) for v in value) or len(value) == 0:
                raise ParamsError(f"parameter '{name}': expected a non-empty list of strings")
            return list(value)
        try:
            out = [float(v) for v in value]
        except (TypeError, ValueError):
            raise ParamsError(f"parameter '{name}': expected a list of numbers") from None
        if not all(math.isfinite(v) for v in out):
            raise ParamsError(f"parameter '{name}': contains a non-finite value")
        return out
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"parameter '{name}': expected a number, got {value!r}")
    if kind == "int" and float(value) != int(value):
        raise ParamsError(f"parameter '{name}': expected an integer, got {value!r}")
    number = int(value) if kind == "int" else float(value)
    if not math.isfinite(number):
        raise ParamsError(f"parameter '{name}': must be finite, got {value!r}")
    if spec.min is not None and number < spec.min:
        raise ParamsError(f"parameter '{name}': {number} is below the minimum {spec.min}")
    if spec.max is not None and number > spec.max:
        raise ParamsError(f"parameter '{name}': {number} is above the maximum {spec.max}")
    return number


def validate_params(
    node: str,
    specs: Sequence[ParamSpec],
    model_prefixes: Sequence[str],
    params: Mapping[str, Any],
) -> dict[str, Any]:
    """Validate nested or flat parameters of ``node`` against ``specs``; return flat
    values with defaults.  (:func:`piezo_openloop.registry.validate` gives a node's own
    specs and checks.)

    Names under ``model_prefixes`` are passed through (the model classes check them); any
    other unknown name is refused, so a typo never goes unnoticed.
    """
    by_name = {s.name: s for s in specs}
    flat = flatten(params) if any(isinstance(v, Mapping) for v in params.values()) else dict(params)
    out = {name: s.default for name, s in by_name.items()}
    prefixes = tuple(model_prefixes)
    for name, value in flat.items():
        if name in by_name:
            out[name] = check_value(by_name[name], value)
        elif name == USE_SIM_TIME:
            check_use_sim_time(value)
        elif name.startswith(prefixes):
            out[name] = value
        else:
            raise ParamsError(f"{node}: unknown parameter '{name}'")
    return resolve_auto(out)


def check_driver_limits(p: Mapping[str, Any]) -> None:
    """actuator_driver: the voltage range is not empty."""
    if p["limits.v_min"] >= p["limits.v_max"]:
        raise ParamsError("parameter 'limits.v_min': must be below limits.v_max")


def check_pi_output_range(p: Mapping[str, Any]) -> None:
    """pi_controller: the output range is not empty."""
    if not p["u_min"] < p["u_max"]:
        raise ParamsError("parameter 'u_min': must be below u_max")


def subtree(flat: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """The parameters below ``prefix.`` as a nested mapping (e.g. a model's parameters)."""
    p = prefix.rstrip(".") + "."
    return unflatten({k[len(p) :]: v for k, v in flat.items() if k.startswith(p)})
