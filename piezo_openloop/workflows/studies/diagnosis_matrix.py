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
from piezo_openloop.workflows.studies.diagnosis_render import (
    expected,
    is_hit,
    render,
    render_anchor,
    render_by,
    render_compensation,
    render_detectability,
    render_real,
    render_rerun,
)
from piezo_openloop.workflows.studies.foreign_pairs import PAIR_ROW, make_pair_case
from piezo_openloop.workflows.studies.foreign_plants import (
    RINGING_ROW,
    ROWS,
    identify_nominal,
    make_case,
    make_ringing_case,
)

COLUMNS = (*ROWS[1:], "hysteresis", "none")
# the issue-28 ringing record and the pair (creep + thermal drift) after the nine rows
MATRIX_ROWS = (*ROWS, RINGING_ROW, PAIR_ROW)


def case_diagnosis(row: str, seed: int, index: int, anchor: bool = False):
    """(the diagnosis, the case) of one matrix case: seeds [seed, row index, index]; the
    ringing row (:func:`.foreign_plants.make_ringing_case`) with the model identified
    on its steady part and no references, the others (:func:`.foreign_plants.make_case`)
    with the model identified on the calibration triangles and the case's references."""
    rng = np.random.default_rng([seed, MATRIX_ROWS.index(row), index])
    if row == RINGING_ROW:
        case = make_ringing_case(rng)
        model = identify_model([("hysteresis", case.steady)], ["hysteresis"])
        return diagnose(case.measured, model), case
    case = make_pair_case(rng) if row == PAIR_ROW else make_case(row, rng)
    model = identify_nominal(case, identify_model)
    d = diagnose(case.measured, model, {"anchor": bool(anchor)}, references=case.references)
    return d, case


def run_ringing_case(seed: int, index: int) -> dict[str, Any]:
    """One ringing case (:func:`.foreign_plants.make_ringing_case`, seeds [seed, 9,
    index]): the model ``identify --parts hysteresis`` on the steady part (the sine),
    ``diagnose`` on the whole record without references, as the issue's record was."""
    d, case = case_diagnosis(RINGING_ROW, seed, index)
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
    rerun`) and the fitted augmentation, held-out RMS over the nominal model's, on the
    record and on the named effects' part of it (``effect_ratio``: ``halved``)."""
    again = d.rerun or {}
    before = float(again.get("holdout_rms_before_m", 0.0))
    fitted = float(again.get("holdout_rms_fitted_m", 0.0))
    return {
        "right": bool(row != "none" and is_hit(row, d.names)),
        "rerun_ratio": float(again.get("ratio", float("nan"))),
        "fitted_ratio": fitted / before if before > 0 else float("nan"),
        "effect_ratio": float(again.get("effect_ratio", float("nan"))),
        "effect_ratio_fitted": float(again.get("effect_ratio_fitted", float("nan"))),
        "halved": bool(again.get("halved", False)),
        "unexplained": len(d.unexplained),
    }


def run_case(row: str, seed: int, index: int, anchor: bool = False) -> dict[str, Any]:
    """One case: {row, first, names, plant, effect_rms_m, noise_m, holdout before/after,
    the rerun}; ``anchor``: diagnose's ``anchor`` option (start from the
    reference-anchored model).  The ringing row: :func:`run_ringing_case`."""
    if row == RINGING_ROW:
        return run_ringing_case(seed, index)
    d, case = case_diagnosis(row, seed, index, anchor)
    model = d.model_in
    return {
        **anchor_figures(case.references, case.measured, model, d.sensor_offset_m),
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


def anchor_figures(
    references, measured, model: dict[str, Any], sensor_offset_m: float = 0.0
) -> dict[str, Any]:
    """The reference anchor (:mod:`piezo_openloop.diagnose.anchor`) of one case: the
    model's own error on each reference held out, nominal and anchored (fractions of
    stroke, mean square over the references, as a RMS), whether leave-one-reference-out
    chose a correction at all, and the measured run's error nominal and anchored (the
    null row: the effect-free run; other rows include their effect).  The records in
    the model's frame: ``sensor_offset_m`` (the identification's) taken off, as
    ``diagnose`` does."""
    from piezo_openloop.diagnose.anchor import AnchorRecord, anchored_model, fit_anchor
    from piezo_openloop.diagnose.events import validation_masks
    from piezo_openloop.diagnose.predictor import ModelPredictor

    def record(run) -> AnchorRecord:
        v = np.asarray(run.voltage, float)
        y = np.asarray(run.displacement, float) - sensor_offset_m
        train, hold, *_ = validation_masks(v, 8)
        return AnchorRecord(v, y, np.isfinite(y) & np.isfinite(v), train, hold,
                            1.0 / float(run.sample_rate_hz))  # fmt: skip

    anchor = fit_anchor(model, [record(r) for r in references])
    if anchor is None:
        return {}
    m = measured
    y = np.asarray(m.displacement, float) - sensor_offset_m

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
    hits = {r: sum(is_hit(r, c["names"]) for c in cases if c["row"] == r) for r in rows}
    hit = {r: hits[r] / max(1, int(cases_per_row)) for r in rows}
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
    from piezo_openloop.identify.model_io import write_model
    from piezo_openloop.params.files import load_params
    from piezo_openloop.workflows.studies.foreign_plants import feedforward_drive

    rng = np.random.default_rng([seed, ROWS.index(row), index])
    case = make_case(row, rng)
    model = identify_nominal(case, identify_model)
    d = diagnose(case.measured, model, references=case.references)
    folder = Path(folder)
    nominal = folder / f"{row}_{index}_nominal.yaml"
    write_model(model, nominal)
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


DEFAULT_REAL_DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "yan9a"
REAL_FIT_FRACTION = 0.6  # of model.csv fitted; the rest is the reference record


def real_data(folder: str | Path) -> dict[str, Any]:
    """diagnose on the yan9a records (module docstring): names, RMS, evidence, where."""
    from piezo_openloop.io import load_run

    folder = Path(folder)
    cal = load_run(folder / "model.csv")
    measured = load_run(folder / "test.csv")
    k = int(REAL_FIT_FRACTION * len(cal))
    model = identify_model([("hysteresis", cal.select(slice(0, k)))], ["hysteresis"])
    refs = [cal.select(slice(k, None))]
    d = diagnose(measured, model, references=refs)
    return {
        **anchor_figures(refs, measured, model.params, d.sensor_offset_m),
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


__all__ = [
    "COLUMNS",
    "MATRIX_ROWS",
    "compensation_case",
    "compute",
    "expected",
    "real_data",
    "render",
    "render_anchor",
    "render_by",
    "render_compensation",
    "render_detectability",
    "render_real",
    "render_rerun",
    "run_case",
]


if __name__ == "__main__":  # pragma: no cover - manual run
    raise SystemExit(main())
