"""piezo-openloop validate: how well a model predicts records it was not fitted on
(:mod:`piezo_openloop.identify.validation`; docs/interfaces.md "validate")."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from piezo_openloop.errors import CommandError


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="model YAML written by identify or calibrate")
    p.add_argument(
        "--data",
        action="append",
        required=True,
        metavar="RUN",
        help="a bag folder or lab CSV the model was not fitted on (repeatable)",
    )
    p.add_argument(
        "--tare",
        action="store_true",
        help="estimate each record's sensor offset (one constant) before scoring; the "
        "figure without it is printed beside it",
    )
    p.add_argument("--channel", default=None, help="channel of multi-channel runs")
    p.add_argument("--from-s", type=float, default=0.0, help="score from this time on (s)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.identify import IdentificationError, read_model
    from piezo_openloop.identify.validation import baseline_params, score_run, score_table
    from piezo_openloop.io import load_run

    if not Path(args.model).is_file():
        raise CommandError(f"--model {args.model}: no such file")
    from piezo_openloop.identify.model_io import sensor_offset

    model = read_model(args.model)
    params = model.params
    # the identification records' sensor offset: the model predicts displacement from rest
    known = sensor_offset(model) or 0.0
    if "hysteresis" not in params and "static_gain_m_per_v" not in params:
        raise CommandError(f"--model {args.model}: no hysteresis and no static_gain_m_per_v")
    scores, base = [], []
    for path in args.data:
        run = load_run(path, args.channel)
        try:
            scores.append(score_run(params, run, args.tare, args.from_s, str(path), known))
            if "static_gain_m_per_v" in params:
                base.append(score_run(baseline_params(params), run, args.tare, args.from_s))
        except (IdentificationError, ValueError) as exc:
            raise CommandError(f"--data {path}: {exc}") from None
    if args.json:
        out = {"model": str(args.model), "tare": bool(args.tare), "records": [],
               "identification_sensor_offset_m": known}  # fmt: skip
        for i, s in enumerate(scores):
            row = s.to_dict()
            if base:
                row["baseline"] = {
                    "fit_pct": base[i].fit_pct,
                    "max_error_pct": base[i].max_error_pct,
                }
            out["records"].append(row)
        print(json.dumps(out, indent=2))
        return 0
    print(score_table(scores, base or None))
    for s in scores:
        tare = f"sensor offset {s.sensor_offset_m * 1e6:.3g} um estimated" if s.tared else "no tare"
        print(
            f"{s.name}: fit {s.fit_pct:.2f} % ({tare}; {s.fit_raw_pct:.2f} % without the tare, "
            f"with the identification's sensor offset {known * 1e6:.4g} um), "
            f"max error {s.max_error_pct:.2f} % of the {s.stroke_m * 1e6:.4g} um stroke"
        )
    return 0
