"""``piezo-openloop compare RUN [RUN ...] --baseline RUN [--json FILE] [--plots DIR]``.

The docs/models.md s.6 figures of each run beside the baseline's (docs/interfaces.md CLI contract):
a table on the terminal, optionally a JSON document and PNG plots.  RUN is a bag folder
or a lab CSV; several RUNs (e.g. the ZV and ZVD shaped runs against the unshaped
baseline) are compared with the same baseline.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piezo_openloop.io import RunData, RunDataError, load_run
from piezo_openloop.io.json_out import dumps_finite

from .figures import FigureOptions, run_figures
from .report import ComparedRun, comparison_document, comparison_table, write_plots
from .scenario import Scenario, chain_description, chain_label, detect_scenario

OPTION_FLAGS = {
    "skip_s": "--skip",
    "stroke_m": "--stroke",
    "band": "--band",
    "creep_t0_s": "--creep-t0",
    "step_window_s": "--step-window",
}


def _command_error(message: str) -> Exception:
    # imported here: piezo_openloop.cli.commands imports this module to wire the command
    from piezo_openloop.errors import CommandError

    return CommandError(message)


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``compare``."""
    parser.add_argument(
        "run",
        nargs="+",
        metavar="RUN",
        help="bag folder or lab CSV to compare; several for e.g. ZV and ZVD runs",
    )
    parser.add_argument("--baseline", required=True, metavar="RUN", help="the run to compare with")
    parser.add_argument(
        "--channel", default=None, help="channel of multi-channel runs (default: the first)"
    )
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots into this folder")
    parser.add_argument(
        "--skip",
        type=float,
        default=0.0,
        metavar="S",
        help="seconds ignored at the start for error figures of triangle/sine/sweep/hold "
        "runs (default 0)",
    )
    parser.add_argument(
        "--stroke",
        type=float,
        metavar="M",
        help="stroke (m) for %% of stroke (default: ptp of the reference)",
    )
    parser.add_argument(
        "--band", type=float, default=0.02, help="settling band, fraction of the step (0.02)"
    )
    parser.add_argument(
        "--creep-t0",
        type=float,
        default=0.05,
        metavar="S",
        help="creep drift is y(end of hold) - y(step + S) (default 0.05 s)",
    )
    parser.add_argument(
        "--step-window",
        type=float,
        default=1.0,
        metavar="S",
        help="overshoot and settling are taken over S seconds after each step (default 1)",
    )


def load_compared_run(path: str | Path, channel: str | None = None) -> RunData:
    """A run (channel ``channel``, default the first) ready for the figures: the driver
    watchdog ramp after the last reference stamp and samples without displacement
    dropped.  RunDataError names the file."""
    run = load_run(path, channel)
    if run.displacement is None:
        raise RunDataError(f"{path}: no displacement signal, nothing to compare")
    if run.reference is not None:
        run = run.drop_missing(("reference",))
    run = run.drop_missing(("displacement",))
    if len(run) < 2:
        raise RunDataError(f"{path}: fewer than 2 samples with both reference and displacement")
    run.source = str(path)
    return run


def _duration(run: RunData) -> float:
    return float(run.time[-1] - run.time[0])


def _check_comparable(path: str, run: RunData, base_path: str, base: RunData) -> None:
    d, db = _duration(run), _duration(base)
    period = 1.0 / max(float(base.sample_rate_hz or 0.0), float(run.sample_rate_hz or 0.0), 1e-9)
    if abs(d - db) > max(0.01 * db, 2.0 * period):
        raise _command_error(
            f"{path}: lasts {d:.6g} s, baseline {base_path} lasts {db:.6g} s: "
            "runs of different length are not comparable"
        )


def _scenario(paths: list[str], runs: list[RunData]) -> Scenario:
    found = [
        detect_scenario(r.run_info, r.time, r.reference, float(r.sample_rate_hz or 0.0))
        for r in runs
    ]
    known = [(p, s) for p, s in zip(paths, found, strict=True) if s is not None]
    if not known:
        return Scenario("unknown", source="nothing (no reference, no run info)")
    first_path, first = known[0]
    for path, sc in known[1:]:
        if sc.kind != first.kind:
            raise _command_error(
                f"{path}: a {sc.kind} run ({sc.type or sc.source}), but {first_path} is a "
                f"{first.kind} run ({first.type or first.source}): not comparable"
            )
    return first


def _saturation(path: str, run: RunData) -> dict[str, float] | None:
    """Share of drive samples at each driver limit (limits from the run's configuration
    snapshot); prints it and warns on stderr.  None when the run has no drive or limits."""
    from piezo_openloop.compare.scenario import config_snapshot
    from piezo_openloop.core.metrics import saturation_shares, saturation_warning

    driver = config_snapshot(run.run_info or {}, "actuator_driver") or {}
    limits = driver.get("limits") if isinstance(driver.get("limits"), dict) else None
    if run.voltage is None or not limits or "v_min" not in limits or "v_max" not in limits:
        return None
    lo, hi = float(limits["v_min"]), float(limits["v_max"])
    shares = {**saturation_shares(run.voltage, lo, hi), "limit_v_min": lo, "limit_v_max": hi}
    print(
        f"{path}: at driver limits {100 * shares['v_min']:.3g} % (v_min {lo:g} V), "
        f"{100 * shares['v_max']:.3g} % (v_max {hi:g} V)"
    )
    warning = saturation_warning(shares, lo, hi)
    if warning:
        print(f"{path}: {warning}", file=sys.stderr)
    return shares


def handler(args: argparse.Namespace) -> int:
    """Load the runs, compute the figures, print the table, write JSON and plots."""
    try:
        options = FigureOptions(
            skip_s=args.skip,
            stroke_m=args.stroke,
            band=args.band,
            creep_t0_s=args.creep_t0,
            step_window_s=args.step_window,
        )
    except ValueError as exc:
        name, _, rest = str(exc).partition(":")
        raise _command_error(f"{OPTION_FLAGS.get(name, name)}:{rest}") from None
    paths = [str(args.baseline), *map(str, args.run)]
    runs = [load_compared_run(p, getattr(args, "channel", None)) for p in paths]
    scenario = _scenario(paths, runs)
    for path, run in zip(paths[1:], runs[1:], strict=True):
        _check_comparable(path, run, paths[0], runs[0])
    items = []
    for path, run in zip(paths, runs, strict=True):
        try:
            figures = run_figures(run, scenario, options)
        except ValueError as exc:
            raise _command_error(f"{path}: {exc}") from None
        chain = chain_description(run.run_info)
        items.append(ComparedRun(path, run, chain_label(chain), chain, figures))
    n_base = len(items[0].figures.steps)
    for item in items[1:]:
        if len(item.figures.steps) != n_base:
            raise _command_error(
                f"{item.path}: {len(item.figures.steps)} steps, baseline {paths[0]} has "
                f"{n_base}: not comparable step by step"
            )
    baseline, compared = items[0], items[1:]
    print(comparison_table(scenario, baseline, compared))
    saturation = {item.path: _saturation(item.path, item.run) for item in items}
    plots: list[Path] = []
    if args.plots:
        plots = write_plots(args.plots, scenario, baseline, compared, options)
        for p in plots:
            print(f"plot: {p}")
    if args.json:
        doc = comparison_document(scenario, baseline, compared, options, plots)
        doc["saturation"] = {k: v for k, v in saturation.items() if v is not None}
        out = Path(args.json)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(dumps_finite(doc) + "\n", encoding="utf-8")
        except OSError as exc:
            raise _command_error(f"--json {out}: cannot write ({exc.strerror})") from None
        print(f"json: {out}")
    return 0
