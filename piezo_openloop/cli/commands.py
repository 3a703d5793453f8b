"""The subcommands: one register (arguments) and one handler (work) each."""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

import yaml

from piezo_openloop.cli.saturation import print_saturation, report_saturation, saturation
from piezo_openloop.errors import CommandError, ParamsError
from piezo_openloop.params import rcl_yaml
from piezo_openloop.registry import STAGES


def _new_folder(prefix: str, root: str = "bags") -> Path:
    return Path(root) / f"{prefix}_{datetime.now().strftime('%Y%m%d_%H%M%S_%f')[:-3]}"


def _overrides(args: argparse.Namespace) -> dict:
    out: dict = {}
    if getattr(args, "pacing", None):
        out.setdefault("reference_generator", {})["pacing"] = args.pacing
    for item in getattr(args, "set", None) or []:
        node, sep, rest = item.partition(":")
        name, eq, value = rest.partition("=")
        if not (sep and eq and node and name):
            raise CommandError(f"--set {item!r}: expected NODE:NAME=VALUE (NODE may be *)")
        target = out.setdefault(node, {})
        *parents, leaf = name.split(".")
        for part in parents:
            target = target.setdefault(part, {})
        try:  # as rcl reads -p NAME:=VALUE (1e3 a float, yes a bool)
            target[leaf] = rcl_yaml.value(value)
        except (yaml.YAMLError, ParamsError) as exc:
            reason = " ".join(str(exc).split())
            raise CommandError(f"--set {item!r}: VALUE is not plain YAML ({reason})") from None
    if getattr(args, "bypass", None):
        for stage in args.bypass.split(","):
            stage = stage.strip()
            if stage not in STAGES:
                raise CommandError(f"--bypass: unknown stage '{stage}'")
            out.setdefault(stage, {})["enabled"] = False
    return out


def _run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        default="default",
        help="run configuration: a params file, or a name in config/ (default: default)",
    )
    p.add_argument(
        "--scenario",
        default="default",
        help="a scenario params file, or a name in config/scenarios/ (default: default)",
    )
    p.add_argument(
        "--bypass",
        metavar="STAGES",
        help="comma-separated stages to bypass (input_shaper,creep_compensator,"
        "hysteresis_inverse); all three = the open-loop baseline",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="NODE:NAME=VALUE",
        help="override one parameter, e.g. plant_simulator:seed=3 or "
        "'*:sample_rate_hz=250' (repeatable; VALUE is YAML)",
    )


def bag_topic_counts(bag: Path) -> dict[str, int]:
    """Messages per topic, from the bag's metadata."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return {topic: info.msgcount for topic, info in sorted(reader.topics.items())}


# ---------------------------------------------------------------- run
def register_run(p: argparse.ArgumentParser) -> None:
    _run_options(p)
    p.add_argument("--bag", help="output bag folder (default: bags/run_<time>)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--pacing", choices=("realtime", "lockstep"), help="override the pacing")
    p.add_argument(
        "--single-process",
        action="store_true",
        help="all nodes in one process (still separate nodes over topics)",
    )


def cmd_run(args: argparse.Namespace) -> int:
    from piezo_openloop.graph.launcher import run_graph
    from piezo_openloop.graph.runconfig import resolve_run

    run = resolve_run(args.config, args.scenario, _overrides(args))
    bag = Path(args.bag) if args.bag else _new_folder("run")
    result = run_graph(
        run,
        bag,
        scenario_name=str(args.scenario),
        storage=args.storage,
        single_process=args.single_process,
    )
    print(f"bag: {result.bag}  ({result.wall_s:.1f} s wall, logs in {result.log_dir})")
    for topic, count in bag_topic_counts(result.bag).items():
        print(f"  {topic:40s} {count:8d}")
    from piezo_openloop.io import load_run

    recorded = load_run(result.bag)
    if recorded.voltage is not None and recorded.voltage.size:
        report_saturation(recorded.voltage, run["actuator_driver"])
    return 0


# ---------------------------------------------------------------- simulate
def register_simulate(p: argparse.ArgumentParser) -> None:
    _run_options(p)
    p.add_argument(
        "--out",
        help="output: a bag folder, or a .csv file (lab CSV format); default: bags/sim_<time>",
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")


def cmd_simulate(args: argparse.Namespace) -> int:
    from piezo_openloop.core.reference import sample_count
    from piezo_openloop.errors import Interrupted
    from piezo_openloop.graph.preflight import check_run
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml
    from piezo_openloop.graph.simulate import check_in_memory, simulate_channels, simulate_to_bag
    from piezo_openloop.io import write_lab_csv
    from piezo_openloop.params.schema import subtree

    run = resolve_run(args.config, args.scenario, _overrides(args))
    out = Path(args.out) if args.out else _new_folder("sim")
    check_run(run)
    run_info = {
        "config_yaml": run_params_yaml(run),
        "scenario": str(args.scenario),
        "plant_preset": run["plant_simulator"]["preset"],
        "notes": "offline simulation (piezo-openloop simulate)",
    }
    gen = run["reference_generator"]
    if out.suffix == ".csv":  # a lab CSV holds one channel: one file per channel
        check_in_memory(
            sample_count(subtree(gen, "scenario"), gen["sample_rate_hz"]), "--out F.csv"
        )
        channels = simulate_channels(run)  # every channel, each with its own models and plant
        for one in channels:
            one.run_info = run_info
            path = out if len(channels) == 1 else out.with_name(f"{out.stem}_{one.channel}.csv")
            write_lab_csv(path, one)
            print(f"{path}: channel {one.channel}")
        n, voltage = channels[0].time.size, channels[0].voltage
        shares = saturation(voltage, run["actuator_driver"])
    else:  # streamed: memory does not grow with the duration; a stop keeps the bag
        result = simulate_to_bag(run, out, storage=args.storage, run_info=run_info)
        n, shares = result.samples, result.saturation_shares()
        if result.stopped_by is not None:
            done = "bag finalized" if result.bag_written else "no bag written"
            print(f"{out}: stopped after {n} samples, {done}")
            raise Interrupted(result.stopped_by)
    names = ", ".join(gen["channels"])
    print(f"{out}: {n} samples at {gen['sample_rate_hz']:g} Hz, channels {names}")
    print_saturation(shares, run["actuator_driver"])
    return 0


# ---------------------------------------------------------------- demo
def register_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", help="output folder (default: demo_output/<time>)")
    p.add_argument("--preset", default="bimorph", help="plant preset (default: bimorph)")
    p.add_argument(
        "--reidentify",
        action="store_true",
        help="identify the model again (default: the shipped config/models/PRESET.yaml)",
    )


def cmd_demo(args: argparse.Namespace) -> int:
    from piezo_openloop.workflows.demo import run_demo

    run_demo(args.out, preset=args.preset, reidentify=args.reidentify)
    return 0


# ---------------------------------------------------------------- identify
def register_identify(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        action="append",
        required=True,
        metavar="[PART=]RUN",
        help="a bag folder or lab CSV; PART= (hysteresis, creep, dynamics) says "
        "what it is for (repeatable)",
    )
    p.add_argument(
        "--parts",
        default="hysteresis,creep,dynamics",
        help="models to fit (default: hysteresis,creep,dynamics)",
    )
    p.add_argument("--out", required=True, help="model YAML to write (a ROS 2 params file)")
    p.add_argument(
        "--channel",
        default=None,
        help="channel of multi-channel runs to identify (default: the first); one model "
        "file per channel, for its channel_model_files entry",
    )
    p.add_argument(
        "--plan",
        metavar="MANIFEST",
        help="manifest.yaml written by `plan`: an unlabelled RUN whose file name starts "
        "with a planned drive's name is used for that drive's part",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an identification option (IdentifyOptions field), e.g. "
        "hysteresis_model=shaped_pi, creep_elements=6, shaper=zv (repeatable); "
        "hysteresis_model, creep_form and shaper default to auto (chosen on held-out data; "
        "shaper: zv when the mode is known to 1 %%, else zvd)",
    )


def _identify_options(items: list[str]) -> dict[str, object]:
    import yaml

    from piezo_openloop.identify import IdentifyOptions

    options: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise CommandError(f"--option {item}: expected KEY=VALUE")
        try:
            options[key.strip()] = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            raise CommandError(f"--option {item}: cannot read the value {text!r}") from None
    try:
        IdentifyOptions.from_any(options)
    except (TypeError, ValueError) as exc:
        raise CommandError(f"--option: {exc}") from None
    return options


def cmd_identify(args: argparse.Namespace) -> int:
    from piezo_openloop.identify import PARTS, IdentificationError, identify_model, write_model
    from piezo_openloop.io import load_run

    options = _identify_options(args.option)
    # the command line chooses the hysteresis class and the creep form on held-out data
    # unless told
    options.setdefault("hysteresis_model", "auto")
    options.setdefault("creep_form", "auto")
    options.setdefault("shaper", "auto")
    manifest = None
    if args.plan:
        from piezo_openloop.identify.plan import read_manifest

        try:
            manifest = read_manifest(args.plan)
        except (OSError, ValueError) as exc:
            raise CommandError(f"--plan {args.plan}: {exc}") from None
    runs = []
    for item in args.data:
        part, sep, path = item.partition("=")
        if not sep:
            part, path = None, item
            if manifest is not None:
                from piezo_openloop.identify.plan import label_from_plan

                part = label_from_plan(manifest, path)
        elif part not in PARTS:
            raise CommandError(f"--data {item}: '{part}' is not one of {', '.join(PARTS)}")
        runs.append((part, load_run(path, args.channel)))
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown or not parts:
        raise CommandError(f"--parts {args.parts!r}: expected some of {', '.join(PARTS)}")
    try:
        model = identify_model(runs, parts, options, progress=lambda text: print(text, flush=True))
    except IdentificationError as exc:
        raise CommandError(str(exc)) from None
    write_model(model, args.out)
    print(model.report())
    print(f"model written to {args.out}")
    return 0


# ---------------------------------------------------------------- plan
def register_plan(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config", default="default", help="the lab's run configuration (driver limits, rate)"
    )
    p.add_argument("--out", required=True, help="folder for the drive CSVs and manifest.yaml")
    p.add_argument(
        "--first-mode-hz",
        type=float,
        default=None,
        help="the actuator's first mode (Hz) when known: the triangle rates stay below a "
        "tenth of it (default: up to 10 Hz and fs / 20)",
    )


def cmd_plan(args: argparse.Namespace) -> int:
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.identify.plan import read_manifest, write_plan

    run = resolve_run(args.config, None, None)
    driver = run["actuator_driver"]
    fs = float(run["reference_generator"]["sample_rate_hz"])
    lo, hi = float(driver["limits.v_min"]), float(driver["limits.v_max"])
    amp = float(driver.get("limits.max_amplitude_v") or 0.0) or None
    try:
        path = write_plan(lo, hi, fs, args.out, amp, args.first_mode_hz)
    except ValueError as exc:
        raise CommandError(f"plan: {exc}") from None
    for entry in read_manifest(path)["runs"]:
        a, b = entry["voltage_range_v"]
        print(
            f"{Path(args.out) / entry['file']}: {entry['part']}, {entry['duration_s']:.4g} s, "
            f"{a:g} .. {b:g} V"
        )
    for note in read_manifest(path)["notes"]:
        print(f"note: {note}")
    print(f"manifest: {path} (record each drive, then: identify --plan {path} --data RUN ...)")
    return 0


# ---------------------------------------------------------------- feedforward
def register_feedforward(p: argparse.ArgumentParser) -> None:
    from piezo_openloop.cli.feedforward import register

    register(p)


def cmd_feedforward(args: argparse.Namespace) -> int:
    from piezo_openloop.cli.feedforward import handler

    return handler(args)


# ---------------------------------------------------------------- in their own packages
def _lazy(module: str):
    """A subcommand whose register/handler live in ``module`` (imported when used)."""
    import importlib

    def register(p: argparse.ArgumentParser) -> None:
        importlib.import_module(module).register(p)

    def handler(args: argparse.Namespace) -> int:
        return importlib.import_module(module).handler(args)

    return register, handler


COMMANDS = {
    "run": (register_run, cmd_run),
    "simulate": (register_simulate, cmd_simulate),
    "demo": (register_demo, cmd_demo),
    "identify": (register_identify, cmd_identify),
    "feedforward": (register_feedforward, cmd_feedforward),
    "plan": (register_plan, cmd_plan),
    "compare": _lazy("piezo_openloop.compare.cli"),
    "diagnose": _lazy("piezo_openloop.diagnose.cli"),
    "thesis-pi": _lazy("piezo_openloop.workflows.studies.thesis_pi"),
    "results": _lazy("piezo_openloop.workflows.results"),
    "reindex": _lazy("piezo_openloop.cli.reindex"),
    "replay": _lazy("piezo_openloop.cli.replay"),
    "validate": _lazy("piezo_openloop.cli.validate"),
    "calibrate": _lazy("piezo_openloop.calibrate.cli"),
}
HELP = {
    "run": "the node graph for one configuration and scenario, recorded to a bag",
    "simulate": "the same chain offline (no ROS), to a bag or CSV",
    "demo": "baseline and compensated runs on the simulated actuator, compared",
    "identify": "fit the compensator models from recorded runs",
    "feedforward": "the compensator chain offline on a reference trajectory (CSV)",
    "plan": "the calibration drives (CSV + manifest) a lab records for identify",
    "compare": "offline comparison of a run against a baseline",
    "diagnose": "find and name what a model is missing, add it",
    "thesis-pi": "the thesis's PI feedback baseline beside the open-loop chain (offline study)",
    "results": "the reproduction report: our figures beside the papers' (docs/results.md)",
    "reindex": "rebuild the index and metadata of a bag whose recorder was killed",
    "replay": "a recorded reference (or drive) through the chain again, compared with the bag",
    "validate": "score a model on records it was not fitted on (fit %, max error, per part)",
    "calibrate": "plan, record through the graph, identify and validate a lab's actuator",
}
