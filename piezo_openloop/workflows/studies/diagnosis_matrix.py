"""Confusion matrix of ``diagnose`` on foreign plants (issue 17): hidden effect x first named.

For every row of :data:`.foreign_plants.ROWS` (``none`` = the null: the same actuator,
a new signal) and the ringing row (:func:`.foreign_plants.make_ringing_case`, issue 28),
``cases_per_row`` random cases (:func:`.foreign_plants.make_case`, seeds
[seed, row index, case index]): the nominal model is ``identify --parts hysteresis`` on
the case's calibration triangles, then ``diagnose`` runs on the measured run with the
case's reference records (calibration-like runs the model was not fitted to).  The
column is the first effect named (``none`` when nothing is named).

Real data (:func:`real_data`): the measured micromanipulator records of
yan9a/DiscreteBacklashOperator (MIT licence, ``shared/data/yan9a``): the nominal model is
``identify --parts hysteresis`` on the first 60 % of ``model.csv``, its last 40 % is the
reference record, ``test.csv`` the measured run.

Run: ``python -m piezo_openloop.workflows.studies.diagnosis_matrix [--cases N] [--seed S]
[--real-data DIR] [--anchor]`` (progress on stderr, Markdown on stdout; DIR defaults to
``../shared/data/yan9a`` beside the repository, skipped when absent;
``--compensation N``: the compensation rerun on N creep and N vibration cases;
``--anchor``: diagnose with its ``anchor`` option, from the reference-anchored model).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.diagnose import diagnose
from piezo_openloop.identify import identify_model
from piezo_openloop.workflows.studies.foreign_plants import (
    RINGING_ROW,
    ROWS,
    identify_nominal,
    make_case,
    make_ringing_case,
)

COLUMNS = (*ROWS[1:], "hysteresis", "none")
MATRIX_ROWS = (*ROWS, RINGING_ROW)  # the issue-28 ringing record after the nine rows
EXPECTED = {RINGING_ROW: "vibration"}  # the name a row's hidden effect should get


def expected(row: str) -> str:
    """The column that is a hit on ``row`` (the row itself, ``vibration`` for ringing)."""
    return EXPECTED.get(row, row)


def run_ringing_case(seed: int, index: int) -> dict[str, Any]:
    """One ringing case (:func:`.foreign_plants.make_ringing_case`, seeds [seed, 9,
    index]): the model ``identify --parts hysteresis`` on the steady part (the sine),
    ``diagnose`` on the whole record without references, as the issue's record was."""
    rng = np.random.default_rng([seed, len(ROWS), index])
    case = make_ringing_case(rng)
    model = identify_model([("hysteresis", case.steady)], ["hysteresis"]).params
    d = diagnose(case.measured, model)
    steady = np.asarray(case.measured.time) >= float(case.steady.time[0])
    stroke = float(np.ptp(d.measured))
    own = float(np.sqrt(np.mean((d.measured - d.predicted_before)[steady] ** 2)))
    return {
        "row": RINGING_ROW,
        "first": d.names[0] if d.names else "none",
        "names": list(d.names),
        "plant": case.plant.kind,
        "effect_rms_m": case.ring_peak_m,
        "noise_m": case.plant.noise_m,
        "holdout_rms_before_m": d.holdout_rms_before,
        "holdout_rms_after_m": d.holdout_rms_after,
        "model_error_fraction": own / stroke if stroke > 0 else 0.0,
        "stroke_m": stroke,
        **_rerun_figures(d, RINGING_ROW),
    }


def _rerun_figures(d, row: str) -> dict[str, Any]:
    """The rerun with the model as written (:func:`piezo_openloop.diagnose.disagreement.
    rerun`) and the fitted augmentation, held-out RMS over the nominal model's."""
    again = d.rerun or {}
    before = float(again.get("holdout_rms_before_m", 0.0))
    fitted = float(again.get("holdout_rms_fitted_m", 0.0))
    return {
        "right": bool(d.names[:1] == [expected(row)]),
        "rerun_ratio": float(again.get("ratio", float("nan"))),
        "fitted_ratio": fitted / before if before > 0 else float("nan"),
        "halved": bool(again.get("halved", False)),
        "unexplained": len(d.unexplained),
    }


def run_case(row: str, seed: int, index: int, anchor: bool = False) -> dict[str, Any]:
    """One case: {row, first, names, plant, effect_rms_m, noise_m, holdout before/after,
    the rerun}; ``anchor``: diagnose's ``anchor`` option (start from the
    reference-anchored model).  The ringing row: :func:`run_ringing_case`."""
    if row == RINGING_ROW:
        return run_ringing_case(seed, index)
    rng = np.random.default_rng([seed, ROWS.index(row), index])
    case = make_case(row, rng)
    model = identify_nominal(case, identify_model)
    d = diagnose(case.measured, model, {"anchor": bool(anchor)}, references=case.references)
    return {
        **anchor_figures(case.references, case.measured, model),
        "row": row,
        "first": d.names[0] if d.names else "none",
        "names": list(d.names),
        "plant": case.plant.kind,
        "effect_rms_m": case.effect_rms_m,
        "noise_m": case.plant.noise_m,
        "holdout_rms_before_m": d.holdout_rms_before,
        "holdout_rms_after_m": d.holdout_rms_after,
        "model_error_fraction": float(d.model_error.get("holdout_rms_fraction", 0.0)),
        "stroke_m": float(np.ptp(d.measured)),
        **_rerun_figures(d, row),
    }


def anchor_figures(references, measured, model: dict[str, Any]) -> dict[str, Any]:
    """The reference anchor (:mod:`piezo_openloop.diagnose.anchor`) of one case: the
    model's own error on each reference held out, nominal and anchored (fractions of
    stroke, mean square over the references, as a RMS), whether leave-one-reference-out
    chose a correction at all, and the measured run's error nominal and anchored (the
    null row: the effect-free run; other rows include their effect)."""
    from piezo_openloop.diagnose.anchor import AnchorRecord, anchored_model, fit_anchor
    from piezo_openloop.diagnose.events import validation_masks
    from piezo_openloop.diagnose.predictor import ModelPredictor

    def record(run) -> AnchorRecord:
        v, y = np.asarray(run.voltage, float), np.asarray(run.displacement, float)
        train, hold, *_ = validation_masks(v, 8)
        return AnchorRecord(v, y, np.isfinite(y) & np.isfinite(v), train, hold,
                            1.0 / float(run.sample_rate_hz))  # fmt: skip

    anchor = fit_anchor(model, [record(r) for r in references])
    if anchor is None:
        return {}
    m = measured
    y = np.asarray(m.displacement, float)

    def error(tree: dict[str, Any]) -> float:
        e = y - ModelPredictor(tree, 1.0 / float(m.sample_rate_hz)).predict(m.voltage)
        return float(np.sqrt(np.nanmean(e * e)) / (np.nanmax(y) - np.nanmin(y)))

    return {
        "anchor_used": not anchor.is_zero,
        "anchor_nominal_fraction": float(np.sqrt(np.mean(np.square(anchor.nominal_fraction)))),
        "anchor_loro_fraction": float(np.sqrt(np.mean(np.square(anchor.anchored_fraction)))),
        "measured_nominal_fraction": error(model),
        "measured_anchored_fraction": error(anchored_model(model, anchor)),
    }


def render_anchor(figures: dict) -> list[str]:
    """Markdown lines: does the reference anchor shrink the model's own error out of
    sample?  Per plant kind, medians over every case (null row: the measured run too)."""
    cases = [c for c in figures["cases"] if "anchor_used" in c]
    if not cases:
        return []
    lines = [
        "Reference anchor (a static-map correction fitted on the reference records, ridge "
        "by leave-one-reference-out; `diagnose/anchor.py`): the model's own error, % of "
        "stroke (median over the cases), each reference held out, nominal -> anchored; the "
        "cases where leave-one-out chose a correction at all; the null row's measured run, "
        "nominal -> anchored.  `diagnose` starts from it only with its `anchor` option "
        "(`--anchor`; off by default: with it on, the hit rates were not better).",
        "",
        "| plant kind | cases | held-out reference, nominal -> anchored | correction chosen | "
        "null run, nominal -> anchored |",
        "|---|---|---|---|---|",
    ]

    def pair(cs: list[dict], before: str, after: str) -> str:
        if not cs:
            return "-"
        a = np.median([c[before] for c in cs]) * 100
        b = np.median([c[after] for c in cs]) * 100
        return f"{a:.2f} -> {b:.2f}"

    for kind in sorted({c["plant"] for c in cases}):
        cs = [c for c in cases if c["plant"] == kind]
        null = [c for c in cs if c["row"] == "none"]
        ref = pair(cs, "anchor_nominal_fraction", "anchor_loro_fraction")
        run = pair(null, "measured_nominal_fraction", "measured_anchored_fraction")
        used = sum(c["anchor_used"] for c in cs)
        lines.append(f"| {kind} | {len(cs)} | {ref} | {used}/{len(cs)} | {run} |")
    return lines


def compute(
    cases_per_row: int,
    seed: int,
    rows: tuple[str, ...] = MATRIX_ROWS,
    progress=None,
    anchor: bool = False,
) -> dict:
    """{"cases_per_row", "seed", "rows", "columns", "counts": {row: {column: n}},
    "hit_rate": {row: fraction}, "cases": [run_case dicts], "anchor"}."""
    counts = {r: dict.fromkeys(COLUMNS, 0) for r in rows}
    cases = []
    for row in rows:
        for i in range(int(cases_per_row)):
            c = run_case(row, seed, i, anchor)
            counts[row][c["first"]] += 1
            cases.append(c)
            if progress:
                progress(f"{row} {i + 1}/{cases_per_row}: {c['first']} ({c['plant']})")
    hit = {r: counts[r][expected(r)] / max(1, int(cases_per_row)) for r in rows}
    return {
        "cases_per_row": int(cases_per_row),
        "seed": int(seed),
        "rows": list(rows),
        "columns": list(COLUMNS),
        "counts": counts,
        "hit_rate": hit,
        "cases": cases,
        "anchor": bool(anchor),
    }


def compensation_case(row: str, seed: int, index: int, folder: str | Path) -> dict[str, Any]:
    """The compensation rerun of one case: the measured run's reference (m) through the
    chain (:func:`.foreign_plants.feedforward_drive`) with the nominal and with the
    augmented model, on the case's noise-free plant.  Tracking RMS (fraction of the
    reference's range) overall and within holds (each step unit's mean removed: the
    drift and ringing a creep compensator or a shaper acts on, not the level error of
    the static model), and ``*_after_shaper``: within holds from the end of the augmented
    model's shaper on (its last impulse; the same window for both models), the residual
    vibration.  A shaper delays the motion by its span against the raw step reference,
    so the whole-hold figure also counts that transition, which no feedforward avoids."""
    from piezo_openloop.core.shaping import shaper_from_params
    from piezo_openloop.diagnose.effects import centre_units
    from piezo_openloop.diagnose.events import event_units, find_steps
    from piezo_openloop.diagnose.report import write_model_out
    from piezo_openloop.params.files import dump_params, load_params
    from piezo_openloop.workflows.studies.foreign_plants import feedforward_drive

    rng = np.random.default_rng([seed, ROWS.index(row), index])
    case = make_case(row, rng)
    model = identify_nominal(case, identify_model)
    d = diagnose(case.measured, model, references=case.references)
    folder = Path(folder)
    nominal = folder / f"{row}_{index}_nominal.yaml"
    dump_params(model, nominal)
    augmented = write_model_out(d, folder / f"{row}_{index}_augmented.yaml")
    m = case.measured
    ref = np.asarray(m.reference, dtype=float)
    span = float(np.ptp(ref))
    steps = find_steps(ref)
    units = event_units(ref.size, steps)
    shaper = load_params(augmented).get("shaper")
    late = np.ones(ref.size, dtype=bool)  # outside each step's shaper span
    if shaper is not None:
        _, times = shaper_from_params(shaper)
        skip = int(np.ceil(float(np.max(times)) * float(m.sample_rate_hz))) + 1
        for k in steps:
            late[k : k + skip] = False
    out: dict[str, Any] = {"row": row, "index": index, "names": list(d.names),
                           "compensated_by": [e["compensated_by"] for e in d.effects]}  # fmt: skip
    for key, f in (("nominal", nominal), ("augmented", augmented)):
        v = feedforward_drive(str(f), ref, float(m.sample_rate_hz))
        e = case.plant.noise_free(m.time, v, m.temperature) - ref
        out[key] = float(np.sqrt(np.mean(e * e)) / span)
        out[key + "_within_holds"] = float(np.sqrt(np.mean(centre_units(e, units) ** 2)) / span)
        after = centre_units(e[late], units[late])
        out[key + "_after_shaper"] = float(np.sqrt(np.mean(after**2)) / span)
    return out


def render_compensation(rows: list[dict[str, Any]]) -> str:
    lines = [
        "Compensation rerun on foreign plants: tracking RMS in % of the "
        "reference's range, nominal -> augmented model, overall, within holds, and within "
        "holds after the augmented shaper's span (the residual vibration; the same window "
        "for both models).",
        "",
        "| case | named | overall | within holds | after the shaper |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['row']} {r['index']} | {', '.join(r['names']) or '-'} | "
            f"{r['nominal'] * 100:.2f} -> {r['augmented'] * 100:.2f} | "
            f"{r['nominal_within_holds'] * 100:.3f} -> {r['augmented_within_holds'] * 100:.3f} |"
            f" {r['nominal_after_shaper'] * 100:.3f} -> {r['augmented_after_shaper'] * 100:.3f} |"
        )
    return "\n".join(lines) + "\n"


DEFAULT_REAL_DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "yan9a"
REAL_FIT_FRACTION = 0.6  # of model.csv fitted; the rest is the reference record


def real_data(folder: str | Path) -> dict[str, Any]:
    """diagnose on the yan9a records (module docstring): names, RMS, evidence, where."""
    from piezo_openloop.io import load_run

    folder = Path(folder)
    cal = load_run(folder / "model.csv")
    measured = load_run(folder / "test.csv")
    k = int(REAL_FIT_FRACTION * len(cal))
    model = identify_model([("hysteresis", cal.select(slice(0, k)))], ["hysteresis"]).params
    refs = [cal.select(slice(k, None))]
    d = diagnose(measured, model, references=refs)
    return {
        **anchor_figures(refs, measured, model),
        "folder": str(folder),
        "names": list(d.names),
        "validation": d.validation,
        "holdout_rms_before_m": d.holdout_rms_before,
        "holdout_rms_after_m": d.holdout_rms_after,
        "stroke_m": float(np.ptp(d.measured)),
        "effects": [
            {k2: e[k2] for k2 in ("name", "score", "evidence", "compensated_by", "where")}
            for e in d.effects
        ],
        "nuisance": [e["name"] for e in d.nuisance],
    }


def render_real(real: dict) -> str:
    lines = [
        "Real records (yan9a/DiscreteBacklashOperator, MIT): model from the first 60 % of "
        "model.csv, reference its last 40 %, measured test.csv; validation "
        f"`{real['validation']}`; held-out RMS {real['holdout_rms_before_m'] * 1e6:.3f} -> "
        f"{real['holdout_rms_after_m'] * 1e6:.3f} um (stroke {real['stroke_m'] * 1e6:.1f} um); "
        f"named: {', '.join(real['names']) or 'none'}.",
    ]
    if "anchor_used" in real:
        lines[-1] += (
            "  Reference anchor (not used by diagnose): chosen on the reference's own blocks "
            f"({real['anchor_nominal_fraction'] * 100:.2f} -> "
            f"{real['anchor_loro_fraction'] * 100:.2f} % of stroke held out), on the measured "
            f"run {real['measured_nominal_fraction'] * 100:.2f} -> "
            f"{real['measured_anchored_fraction'] * 100:.2f} % of stroke."
        )
    lines += [
        "",
        "| effect | score | evidence | compensated by | first windows (s) |",
        "|---|---|---|---|---|",
    ]
    for e in real["effects"]:
        ev = e["evidence"]
        win = ", ".join(f"{w['t_start']:.2f}-{w['t_end']:.2f}" for w in e["where"][:3])
        lines.append(
            f"| {e['name']} | {e['score']:.2f} | {ev.get('test', '-')}: "
            f"{ev.get('statistic', 0.0):.3g} | {e['compensated_by']} | {win} |"
        )
    return "\n".join(lines) + "\n"


def render(figures: dict) -> str:
    """Markdown: the confusion matrix, the hit rate per row, effect sizes."""
    cols = figures["columns"]
    n = figures["cases_per_row"]
    lines = [
        f"Hidden effect (row) x first effect named (column), {n} random foreign-plant cases "
        f"per row (seed {figures['seed']}; Preisach hysteresis on a coarse relay grid "
        "(`preisach`, a stepped loading curve: a hard case) or a smooth one "
        "(`preisach_smooth`), or Duhem hysteresis; log or fractional creep, two modes, "
        "sensor lag + quantiser; effect RMS 5..40 x sensor noise"
        + (
            "; diagnose from the reference-anchored model, option `anchor`)."
            if figures.get("anchor")
            else ")."
        ),
        "",
        "| hidden \\ named | " + " | ".join(cols) + " | hit rate |",
        "|---|" + "---|" * (len(cols) + 1),
    ]
    for r in figures["rows"]:
        c = figures["counts"][r]
        cells = [f"**{c[k]}**" if k == expected(r) else str(c[k]) for k in cols]
        lines.append(f"| {r} | " + " | ".join(cells) + f" | {figures['hit_rate'][r]:.0%} |")
    lag = ("rate_dependence", "time_delay")
    if all(r in figures["rows"] for r in lag):
        got = {r: sum(figures["counts"][r][k] for k in lag) for r in lag}
        lines += [
            "",
            "The two lag rows are one effect to first order in the lag: a lag of the voltage "
            "before the hysteresis gives y = H[v(t - tau)] ~ y - tau dy/dt, as a delay of the "
            "output does, and at 5..40 x the sensor noise the attenuation that would tell a "
            "first-order lag from a delay, (omega tau)^2 / 2, is below the noise.  Either name "
            f"first: rate_dependence row {got[lag[0]]}/{n}, time_delay row {got[lag[1]]}/{n}.",
        ]
    if RINGING_ROW in figures["rows"]:
        lines += [
            "",
            "Row `ringing` (issue 28): a 5 kHz record whose voltage jump is not a clean step "
            "(a raised cosine of 0.6..1.6 ms) rings a mode at 900..1050 Hz decaying to 5 % in "
            "8..12 ms, then a 1 Hz sine; the model is `identify --parts hysteresis` on the "
            "sine only, `diagnose` runs on the whole record without references; the ring's "
            "peak after the edge is 10..150 x the sensor noise; a hit names `vibration` first.",
        ]
    lines += ["", *render_by(figures, "plant", "plant kind"), "", *render_detectability(figures)]
    lines += ["", *render_rerun(figures)]
    anchor = render_anchor(figures)
    if anchor:
        lines += ["", *anchor]
    return "\n".join(lines) + "\n"


def _hits(cases: list[dict], row: str) -> str:
    """ "hits/cases" of ``row`` among ``cases`` (for the null: nothing named), or "-"."""
    if not cases:
        return "-"
    return f"{sum(c['first'] == expected(row) for c in cases)}/{len(cases)}"


def render_rerun(figures: dict) -> list[str]:
    """Markdown lines: per row, of the cases whose first name is right, how many have
    the held-out residual halved by the rerun with the model as written (and by the
    fitted augmentation), the median ratios; and the cases with an unexplained
    disagreement window."""
    lines = [
        "Rerun with the augmented model (issue 28: a name shrinks the gap), cases whose "
        "first name is right: held-out RMS (on the events' windows when every named effect "
        "is a local event's, else the record) at most half the nominal model's, with the "
        "model as written (`--out-model`) and with the fitted augmentation; medians of the "
        "ratio; cases with an unexplained disagreement window (any row).",
        "",
        "| hidden | right | halved, as written | halved, fitted | median ratio, written / "
        "fitted | unexplained windows |",
        "|---|---|---|---|---|---|",
    ]
    for r in figures["rows"]:
        cs = [c for c in figures["cases"] if c["row"] == r]
        right = [c for c in cs if c.get("right")] if r != "none" else []
        unexplained = sum(1 for c in cs if c.get("unexplained"))
        if not right:
            lines.append(f"| {r} | 0 | - | - | - | {unexplained}/{len(cs)} |")
            continue
        w = sum(c["halved"] for c in right)
        f = sum(c["fitted_ratio"] <= 0.5 for c in right)
        mw = np.nanmedian([c["rerun_ratio"] for c in right])
        mf = np.nanmedian([c["fitted_ratio"] for c in right])
        lines.append(
            f"| {r} | {len(right)} | {w}/{len(right)} | {f}/{len(right)} | "
            f"{mw:.2f} / {mf:.2f} | {unexplained}/{len(cs)} |"
        )
    return lines


def render_by(figures: dict, key: str, title: str) -> list[str]:
    """Markdown lines: the hit rate of every row split by the cases' ``key`` (e.g. the
    plant kind: the coarse Preisach relay grid, the smooth one, Duhem)."""
    kinds = sorted({c[key] for c in figures["cases"]})
    lines = [
        f"Hit rate by {title} (hits/cases; `none`: nothing named):",
        "",
        "| hidden | " + " | ".join(kinds) + " |",
        "|---|" + "---|" * len(kinds),
    ]
    for r in figures["rows"]:
        cs = [c for c in figures["cases"] if c["row"] == r]
        cells = [_hits([c for c in cs if c[key] == k], r) for k in kinds]
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    return lines


def render_detectability(figures: dict) -> list[str]:
    """Markdown lines: per row, effect size against the sensor noise and against the
    model's own error (the nominal model's held-out RMS on the reference records), and
    the hit rate split by effect RMS >= / < that error."""
    lines = [
        "| hidden | effect RMS / noise (median) | model's own error, % of stroke "
        "(median, reference records) | hit rate, effect >= own error | "
        "hit rate, effect < own error |",
        "|---|---|---|---|---|",
    ]
    for r in figures["rows"]:
        cs = [c for c in figures["cases"] if c["row"] == r]
        if not cs:
            continue
        ratio = np.median([c["effect_rms_m"] / c["noise_m"] for c in cs])
        err = np.median([c["model_error_fraction"] for c in cs]) * 100
        big = [c for c in cs if c["effect_rms_m"] >= c["model_error_fraction"] * c["stroke_m"]]
        small = [c for c in cs if c not in big]
        if r == "none":
            lines.append(f"| {r} | - | {err:.2f} | - | - |")
            continue
        lines.append(f"| {r} | {ratio:.1f} | {err:.2f} | {_hits(big, r)} | {_hits(small, r)} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=30, help="random cases per row")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--real-data", default=str(DEFAULT_REAL_DATA), help="yan9a records folder")
    ap.add_argument(
        "--compensation", type=int, default=0, help="compensation rerun on N creep, N vibration"
    )
    ap.add_argument(
        "--anchor", action="store_true", help="diagnose from the reference-anchored model"
    )
    args = ap.parse_args(argv)
    figures = compute(
        args.cases, args.seed, progress=lambda s: print(s, file=sys.stderr), anchor=args.anchor
    )
    print(render(figures))
    if (Path(args.real_data) / "test.csv").is_file():
        print(render_real(real_data(args.real_data)))
    else:
        print(f"(real records not found in {args.real_data}: skipped)")
    if args.compensation > 0:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            rows = [
                compensation_case(row, args.seed, i, tmp)
                for row in ("creep", "vibration")
                for i in range(args.compensation)
            ]
        print(render_compensation(rows))
    return 0


if __name__ == "__main__":  # pragma: no cover - manual run
    raise SystemExit(main())
