"""``piezo-openloop diagnose --measured RUN --model MODEL.yaml [--reference RUN ...]
[--anchor] [--json F] [--plots DIR] [--out-model F]``: export ``register(parser)`` and
``handler(args) -> int``."""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from piezo_openloop.params.files import ParamsError, load_params


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--measured", required=True, help="measured run: bag folder or CSV")
    parser.add_argument("--model", required=True, help="model YAML written by identify")
    parser.add_argument("--channel", default=None, help="channel of a multi-channel run")
    parser.add_argument("--json", default=None, help="write the JSON report here")
    parser.add_argument("--plots", default=None, help="write residual/spectrum/loop PNGs here")
    parser.add_argument("--out-model", default=None, help="write the augmented model here")
    parser.add_argument(
        "--reference",
        action="append",
        default=[],
        help="calibration-like run the model was not fitted to (repeatable): the null, "
        "what the model's own error looks like",
    )
    parser.add_argument(
        "--anchor",
        action="store_true",
        help="with two or more --reference runs, start from the model anchored on them "
        "(a static-map correction chosen by leave-one-reference-out; docs/interfaces.md)",
    )


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.diagnose.report import write_json, write_model_out, write_plots
    from piezo_openloop.diagnose.workflow import diagnose
    from piezo_openloop.errors import CommandError
    from piezo_openloop.identify.model_io import MODEL_KEYS, read_model, sensor_offset
    from piezo_openloop.io import load_run

    run = load_run(args.measured, args.channel)
    params = load_params(args.model)
    unknown = sorted(set(params) - set(MODEL_KEYS))
    if unknown:
        raise ParamsError(f"{args.model}: unknown model key(s) {unknown} (known: {MODEL_KEYS})")
    model = {k: params[k] for k in MODEL_KEYS if k in params}
    if not model:
        raise ParamsError(f"{args.model}: no model parameters (expected some of {MODEL_KEYS})")
    if args.anchor and len(args.reference) < 2:
        raise CommandError(
            f"--anchor: needs two or more --reference runs (got {len(args.reference)}): "
            "the anchor is chosen by leaving one reference out"
        )
    refs = [load_run(r, args.channel) for r in args.reference]
    # values near float range overflow inside the statistics; numpy's warnings would
    # print before the one-line refusal below, which names the cause
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            offset = sensor_offset(read_model(args.model)) or 0.0  # '# sensor_offset_m'
            opts = {"anchor": bool(args.anchor), "sensor_offset_m": offset}
            d = diagnose(run, model, opts, references=refs or None)
        except ValueError as exc:
            raise CommandError(f"{args.measured} / {args.model}: {exc}") from None
        finite = all(map(math.isfinite, (d.residual_rms_before, d.residual_rms_after)))
    if not finite:
        raise CommandError(
            f"{args.measured} / {args.model}: the residual is not finite (values beyond "
            "float range?): nothing to diagnose"
        )
    if args.out_model:
        write_model_out(d, args.out_model)
    if args.json:
        write_json(d, args.json, args.out_model)
    if args.plots:
        write_plots(d, args.plots)
    explains = "none (the model explains the record)"
    if d.unexplained:  # never said while a window disagrees and nothing explains it
        explains = "none named, but the model does not explain the record"
    names = ", ".join(d.names) or explains
    print(f"missing effects: {names}")
    for text in d.unexplained:
        print(f"  {text}")
    print(
        f"residual rms {d.residual_rms_before * 1e6:.4g} -> {d.residual_rms_after * 1e6:.4g} um;"
        f" held out {d.holdout_rms_before * 1e6:.4g} -> {d.holdout_rms_after * 1e6:.4g} um"
    )
    for e in d.effects:
        ev = e["evidence"]
        print(
            f"  {e['name']}: score {e['score']:.3f}, written to {e['written_to']} "
            f"({e['compensated_by']}); evidence: {ev.get('test', '-')} "
            f"{ev.get('statistic', 0.0):.3g}"
        )
        print(f"    action: {e['action']}")
    again = d.rerun
    if d.effects and again:
        verdict = "halved" if again["halved"] else "not halved: " + "; ".join(again["why_not"])
        print(
            f"rerun with the augmented model: held out {again['holdout_rms_before_m'] * 1e6:.4g}"
            f" -> {again['holdout_rms_written_m'] * 1e6:.4g} um ({verdict})"
        )
    return 0
