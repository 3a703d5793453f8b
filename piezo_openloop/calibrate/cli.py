"""piezo-openloop calibrate --config LAB.yaml --out DIR (docs/interfaces.md "calibrate").

From a connected (or simulated) actuator to a validated model in one command: LAB.yaml
read and its driver limits required (calibrate/lab.py), the check drive judged
(calibrate/safety.py), the plan recorded through the graph, resumably
(calibrate/session.py), identified, validated on the held-out parts and reported
(calibrate/report.py).  Progress on stderr; the result's paths and the lines that use
the model on stdout.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        required=True,
        help="LAB.yaml: the lab's run configuration; it must set the actuator_driver's "
        "limits.v_min and limits.v_max; a plant_simulator preset = the simulator (lockstep)",
    )
    p.add_argument("--out", required=True, help="folder for the plan, bags, model and report")
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="0 < S <= 1: the hysteresis ramps and the creep hold S times as long (a short "
        "plan for tests and a first look; default 1, the plan as planned)",
    )


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.calibrate.lab import read_lab
    from piezo_openloop.calibrate.report import (
        usage_lines,
        validate_records,
        write_calibrated,
        write_report,
    )
    from piezo_openloop.calibrate.session import _say, checked, identify_records, record_plan
    from piezo_openloop.errors import CommandError
    from piezo_openloop.identify import write_model

    started = time.monotonic()
    if not 0 < args.time_scale <= 1:
        raise CommandError(f"--time-scale {args.time_scale}: must be in (0, 1]")
    lab = read_lab(args.config)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    where = "the simulator, lockstep" if lab.simulated else "the lab's hardware, real time"
    _say(f"calibrate: {lab.path} on {where}; {lab.v_min:g} .. {lab.v_max:g} V at {lab.fs:g} Hz")
    checked(lab, out)
    rec = record_plan(lab, out, args.time_scale)
    _say("identify: the fitted parts of the records")
    model = identify_records(rec, args.time_scale)
    write_model(model, out / "model.yaml")
    calibrated = write_calibrated(out, lab.path)
    scores = validate_records(model.params, rec)
    wall = time.monotonic() - started
    report = write_report(out, lab.path, model, rec, scores, wall, lab.simulated)
    run_lines, snippet = usage_lines(out, lab.path, lab.simulated)
    for s, b in zip(*scores, strict=True):
        print(
            f"{s.name}: fit {s.fit_pct:.2f} %, max error {s.max_error_pct:.2f} % of stroke "
            f"(baseline V = y/k: {b.fit_pct:.2f} %, {b.max_error_pct:.2f} %)"
        )
    print(f"model: {out / 'model.yaml'}")
    print(f"params: {calibrated}")
    print(f"report: {report}")
    print(run_lines)
    print("params snippet:")
    print(snippet)
    print(f"planned actuator time {rec.planned_s:.1f} s; wall {time.monotonic() - started:.1f} s")
    return 0
