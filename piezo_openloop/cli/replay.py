"""``piezo-openloop replay BAG [--from reference|drive] [--model M] [--graph] [--out DIR]
[--json FILE]``: a recorded reference (or drive) played again through the chain, offline
(default: the blocks ``simulate`` runs) or through the node graph, and compared with the
recording sample for sample (docs/interfaces.md "CLI contract";
:mod:`piezo_openloop.graph.replay`)."""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

from piezo_openloop.errors import CommandError


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="the recorded bag (folder, or its .mcap/.db3 file)")
    p.add_argument(
        "--from",
        dest="source",
        choices=("reference", "drive"),
        default="reference",
        help="what to play: the recorded reference through the stages, driver and plant "
        "(default), or the recorded drive_voltage through the plant",
    )
    p.add_argument(
        "--model",
        help="a model params file (or a name in config/models/) for the three stages, in "
        "place of the recorded ones (default: the recorded run's)",
    )
    p.add_argument(
        "--graph",
        action="store_true",
        help="through the node graph (the reference as a csv scenario of the reference "
        "generator), recorded to a new bag in --out; default offline",
    )
    p.add_argument("--out", help="folder for --graph's bag and CSV (default: bags/replay_<time>)")
    p.add_argument("--channel", help="channel of a multi-channel bag (default: the first)")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.graph import replay
    from piezo_openloop.io import load_run
    from piezo_openloop.io.json_out import dumps_finite

    recorded = replay.trimmed(load_run(args.bag, channel=args.channel), args.source)
    run = replay.recorded_run(recorded)
    model = replay.stage_models(run)
    if args.model:
        run = replay.with_model(run, args.model)
        model = str(args.model)
    if args.graph:
        replayed = _through_graph(recorded, run, args)
        mode = "graph"
    else:
        replayed = replay.replay_offline(recorded, run, args.source)
        mode = "offline"
    result = replay.report(recorded, replayed, args.source, model, mode)
    print(result.table())
    if args.json:
        try:
            Path(args.json).write_text(dumps_finite(result.to_dict()) + "\n", encoding="utf-8")
        except OSError as exc:
            raise CommandError(f"--json {args.json}: cannot write ({exc.strerror})") from None
    return 0


def _through_graph(recorded, run, args: argparse.Namespace):
    """The recorded reference as the generator's csv scenario, through the node graph
    into a new bag; the new bag read back."""
    import numpy as np

    from piezo_openloop.graph.launcher import run_graph
    from piezo_openloop.graph.replay import source_signal, trimmed
    from piezo_openloop.io import load_run, write_reference_csv

    if args.source != "reference":
        raise CommandError("--graph plays the recorded reference; --from drive is offline only")
    out = Path(args.out) if args.out else _new_folder()
    out.mkdir(parents=True, exist_ok=True)
    gen = dict(run["reference_generator"])
    fs = float(gen["sample_rate_hz"])
    reference = source_signal(recorded, "reference")
    csv = out / "reference.csv"
    write_reference_csv(csv, np.arange(reference.size) / fs, reference, sample_rate_hz=fs)
    gen = {k: v for k, v in gen.items() if not k.startswith("scenario.")}
    gen.update(
        {
            "scenario.type": "csv",
            "scenario.file": str(csv.resolve()),
            "scenario.column": "reference",
            "scenario.scale": 1.0,
        }
    )
    run = {**run, "reference_generator": gen}
    result = run_graph(run, out / "bag", scenario_name=f"replay of {recorded.source}")
    print(f"bag: {result.bag}  ({result.wall_s:.1f} s wall, logs in {result.log_dir})")
    return trimmed(load_run(result.bag, channel=recorded.channel))


def _new_folder() -> Path:
    return Path("bags") / f"replay_{datetime.now().strftime('%Y%m%d_%H%M%S_%f')[:-3]}"
