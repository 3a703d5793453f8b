"""Identification benchmark on foreign actuators (issue 23's yardstick; no ROS import).

Per actuator (:class:`~piezo_openloop.workflows.studies.foreign_actuators.ForeignActuator`,
drawn at random: a structure the project did not build), the lab's calibration plan
(:func:`piezo_openloop.identify.plan.planned_drives` for its range and rate, every entry)
is recorded through the actuator (sensor offset, lag, noise, quantiser) into RunData and
identified three ways:

- **baseline**: V = y_r / k, k the least-squares slope of the tared hysteresis record;
  no shaper, no creep compensation;
- **peer**: :func:`piezo_openloop.identify.peer.identify_peer` (plain 10-operator PI by
  NNLS, ZV shaper from the ringing, no creep);
- **project**: :func:`piezo_openloop.identify.workflow.identify_model` on the records
  labelled with the plan's parts, the CLI's parts (hysteresis, creep, dynamics; another
  set with ``project_parts``, ``--project-parts``) and defaults (``hysteresis_model`` and
  ``creep_form`` auto); an ``IdentificationError`` (or a model the chain refuses) is a
  result: counted, its message shown, its metrics +inf.

Each is scored out of sample on the actuator's true displacement
(:mod:`~piezo_openloop.workflows.studies.identification_scoring`: what is scored is
stated there and in the rendered table).  Summaries over the actuators: median and worst
per metric, the share of actuators where the project beats the peer on every reference,
pass/fail against the issue's targets, the dynamics errors and the coverage of the
reported 1-sigma, the CPU of ``identify_model`` (``time.process_time``).  Seeds: the
development seeds are ``DEV_SEED`` and up, the tests' ``TEST_SEED``, the report's
``REPORT_SEED``; actuator i of seed s is drawn from ``default_rng([s, i])``.
``quick=True`` (tests): 3 actuators at 1..2 kHz, an 8 s hold instead of 60 s, fewer
periods.

    python -m piezo_openloop.workflows.studies.identification_benchmark --cases 20 --seed 2027
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.errors import IdentificationError
from piezo_openloop.identify.peer import identify_peer
from piezo_openloop.identify.plan import planned_drives
from piezo_openloop.io.run_data import RunData
from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator
from piezo_openloop.workflows.studies.identification_report import render
from piezo_openloop.workflows.studies.identification_scoring import METRICS, PERIODIC, score

DEV_SEED = 1000
TEST_SEED = 7
REPORT_SEED = 2027
QUICK_CASES = 3
QUICK_FS_HZ = (1000.0, 2000.0)
METHODS = ("baseline", "peer", "project")
PROJECT_PARTS = ("hysteresis", "creep", "dynamics")  # the CLI's --parts default
PROJECT_OPTIONS = {"hysteresis_model": "auto", "creep_form": "auto", "shaper": "auto"}  # the CLI's


def calibration_records(act: ForeignActuator, seed: int) -> list[tuple[str, RunData]]:
    """The planned drives for the actuator's range and rate, recorded from rest (sensor
    noise from ``seed`` + drive index): [(part, RunData)], ``source`` = "<name>.csv"."""
    out = []
    drives = planned_drives(act.v_min, act.v_max, act.fs)
    for i, (name, (part, v)) in enumerate(drives.items()):
        v = np.asarray(v, dtype=float)
        y = act.respond(v, seed + i)
        run = RunData(time=np.arange(v.size) / act.fs, voltage_command=v, drive_voltage=v,
                      displacement=y, sample_rate_hz=act.fs, source=f"{name}.csv")  # fmt: skip
        out.append((part, run))
    return out


def _tared_hysteresis(records: Sequence[tuple[str | None, RunData]]):
    hyst = [r for p, r in records if p == "hysteresis"]
    if not hyst:
        raise ValueError("baseline: no record labelled 'hysteresis'")
    v = np.concatenate([np.asarray(r.voltage, float) for r in hyst])
    y = np.concatenate([np.asarray(r.displacement, float) for r in hyst])
    return v, y - y[0]


def baseline_params(records: Sequence[tuple[str | None, RunData]]) -> dict[str, Any]:
    """{"static_gain_m_per_v": k}: k the least-squares slope (with intercept, so the tare
    does not move it) of displacement on voltage over the hysteresis record(s)."""
    v, y = _tared_hysteresis(records)
    vc = v - v.mean()
    return {"static_gain_m_per_v": float(vc @ (y - y.mean()) / (vc @ vc))}


def project_params(
    records: Sequence[tuple[str | None, RunData]],
    parts: Sequence[str] = PROJECT_PARTS,
    shaper: str = PROJECT_OPTIONS["shaper"],
) -> dict[str, Any]:
    """{"params" | None, "error" | None, "cpu_s", "details"} of ``identify_model`` with the
    CLI's defaults, ``parts`` (default the CLI's) and option ``shaper`` (default the CLI's)."""
    from piezo_openloop.identify.workflow import identify_model

    t0 = time.process_time()
    try:
        options = {**PROJECT_OPTIONS, "shaper": shaper}
        model = identify_model(list(records), list(parts), options)
    except IdentificationError as exc:
        return {"params": None, "error": f"IdentificationError: {exc}",
                "cpu_s": time.process_time() - t0, "details": {}}  # fmt: skip
    return {"params": model.params, "error": None, "cpu_s": time.process_time() - t0,
            "details": model.details}  # fmt: skip


def _score_or_fail(act, params, seed, quick) -> tuple[dict[str, Any], str | None]:
    if params is None:
        return {m: float("inf") for m in METRICS}, None
    try:
        return score(act, params, seed, quick), None
    except ValueError as exc:  # a model the chain refuses (ParamsError is a ValueError)
        return {m: float("inf") for m in METRICS}, f"{type(exc).__name__}: {exc}"


def run_case(
    i: int,
    seed: int,
    quick: bool,
    project_parts: Sequence[str] = PROJECT_PARTS,
    shaper: str = PROJECT_OPTIONS["shaper"],
) -> dict[str, Any]:
    """One actuator: records, three identifications, scores (module docstring)."""
    act = ForeignActuator.random(
        np.random.default_rng([seed, i]), QUICK_FS_HZ if quick else (1000.0, 10000.0)
    )
    records = calibration_records(act, 1000 * seed + 10 * i)
    proj = project_params(records, project_parts, shaper)
    ids = {"baseline": baseline_params(records), "peer": identify_peer(records),
           "project": proj["params"]}  # fmt: skip
    case: dict[str, Any] = {
        "actuator": act.describe(),
        "truth": act.true_params(),
        "plan_s": float(sum(r.time.size for _, r in records) / act.fs),
        "cpu_identify_s": proj["cpu_s"],
        "methods": {},
    }
    for name, params in ids.items():
        metrics, refused = _score_or_fail(act, params, 1000 * seed + 10 * i + 5, quick)
        error = proj["error"] if name == "project" else None
        case["methods"][name] = {"metrics": metrics, "error": error or refused,
                                 "shaper": (params or {}).get("shaper")}  # fmt: skip
    dyn = proj["details"].get("dynamics", {})
    case["sigma"] = {k: float(dyn[k]) for k in ("sigma_wn", "sigma_zeta") if k in dyn}
    return case


def _abs(x: float) -> float:
    return abs(x) if np.isfinite(x) else float("inf")


def better_everywhere(case: dict[str, Any], a: str = "project", b: str = "peer") -> bool:
    """True when method ``a`` beats ``b`` on every reference (periodic max errors,
    overshoot, residual vibration, |drift|) of one case."""
    ma, mb = case["methods"][a]["metrics"], case["methods"][b]["metrics"]
    return all(_abs(ma[m]) < _abs(mb[m]) for m in METRICS)


def summarise(cases: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and worst per metric and method (failures +inf, nothing dropped), the
    share beating the peer, dynamics errors and 1-sigma coverage, pass/fail."""
    n = len(cases)
    table: dict[str, dict[str, tuple[float, float]]] = {}
    for m in METRICS:
        table[m] = {}
        for meth in METHODS:
            vals = np.array([_abs(c["methods"][meth]["metrics"][m]) for c in cases])
            table[m][meth] = (float(np.median(vals)), float(np.max(vals)))
    base = np.array([c["methods"]["baseline"]["metrics"]["residual_um"] for c in cases])
    ratio = {meth: float(np.median([_abs(c["methods"][meth]["metrics"]["residual_um"]) / b
                                    for c, b in zip(cases, base, strict=True)]))
             for meth in METHODS}  # fmt: skip
    dyn: dict[str, Any] = {"cases_below_fs8": 0}
    below = [c for c in cases if c["truth"]["below_fs8"][0]]
    dyn["cases_below_fs8"] = len(below)
    for meth in ("peer", "project"):
        for key in ("wn_rel_err", "zeta_rel_err"):
            vals = np.array([_abs(c["methods"][meth]["metrics"].get(key, np.inf)) for c in below])
            vals = np.where(np.isnan(vals), np.inf, vals)
            dyn[f"{meth}_{key}"] = (
                (float(np.median(vals)), float(np.max(vals))) if vals.size else (np.nan, np.nan)
            )
    cover = {"wn": [], "zeta": []}
    for c in below:
        sh = c["methods"]["project"]["shaper"]
        for key, sig in (("wn", "sigma_wn"), ("zeta", "sigma_zeta")):
            if sh is not None and sig in c["sigma"]:
                cover[key].append(abs(sh[key] - c["truth"][key]) <= c["sigma"][sig])
    dyn["coverage"] = {k: (int(sum(v)), len(v)) for k, v in cover.items()}
    better = [better_everywhere(c) for c in cases]
    failed = [c["methods"]["project"]["error"] for c in cases if c["methods"]["project"]["error"]]
    return {
        "n": n,
        "table": table,
        "residual_vs_baseline": ratio,
        "dynamics": dyn,
        "better_than_peer": (int(sum(better)), n),
        "peer_better_than_baseline_periodic": int(
            sum(
                all(
                    _abs(c["methods"]["peer"]["metrics"][m])
                    < _abs(c["methods"]["baseline"]["metrics"][m])
                    for m in PERIODIC
                )
                for c in cases
            )
        ),
        "project_failures": failed,
        "cpu_identify_s": [c["cpu_identify_s"] for c in cases],
        "plan_s": [c["plan_s"] for c in cases],
    }


def _timed_case(
    i: int, seed: int, quick: bool, parts: Sequence[str], shaper: str
) -> dict[str, Any]:
    t0 = time.process_time()
    case = run_case(i, seed, quick, parts, shaper)
    case["cpu_case_s"] = time.process_time() - t0
    return case


def compute(
    cases: int = 20,
    seed: int = REPORT_SEED,
    quick: bool = False,
    jobs: int = 1,
    progress=None,
    project_parts: Sequence[str] = PROJECT_PARTS,
    shaper: str = PROJECT_OPTIONS["shaper"],
) -> dict[str, Any]:
    """The benchmark: ``cases`` actuators of ``seed`` (``quick``: ``QUICK_CASES``), on
    ``jobs`` processes (the result does not depend on it); ``progress``: optional
    callable(str), told each finished actuator; ``shaper``: the project's shaper option."""
    n = QUICK_CASES if quick else int(cases)
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(jobs) as pool:
            futures = [
                pool.submit(_timed_case, i, seed, quick, project_parts, shaper) for i in range(n)
            ]
            per_case = []
            for i, f in enumerate(futures):
                per_case.append(f.result())
                _tell(progress, i, per_case[-1])
    else:
        per_case = []
        for i in range(n):
            per_case.append(_timed_case(i, seed, quick, project_parts, shaper))
            _tell(progress, i, per_case[-1])
    return {"seed": seed, "quick": quick, "cases": per_case, "summary": summarise(per_case),
            "cpu_total_s": float(sum(c["cpu_case_s"] for c in per_case)),
            "project_parts": list(project_parts), "project_shaper": shaper}  # fmt: skip


def _tell(progress, i: int, case: dict[str, Any]) -> None:
    if progress is not None:
        err = case["methods"]["project"]["error"]
        tail = f"; project: {err[:80]}" if err else ""
        progress(f"[{i}] {case['actuator']}: {case['cpu_case_s']:.1f} s CPU "
                 f"(identify {case['cpu_identify_s']:.1f} s){tail}")  # fmt: skip


__all__ = [
    "DEV_SEED",
    "REPORT_SEED",
    "TEST_SEED",
    "baseline_params",
    "calibration_records",
    "compute",
    "identify_peer",
    "project_params",
    "render",
    "score",
]


def main(argv: Sequence[str] | None = None) -> None:  # pragma: no cover - the command
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--seed", type=int, default=REPORT_SEED)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="processes (the result is the same)")
    ap.add_argument("--project-parts", default=",".join(PROJECT_PARTS),
                    help="the parts identify_model fits (default the CLI's)")  # fmt: skip
    ap.add_argument("--project-shaper", default=PROJECT_OPTIONS["shaper"],
                    help="the project's shaper option (default the CLI's)")  # fmt: skip
    ap.add_argument("--json", default="", help="also write the result to this JSON file")
    args = ap.parse_args(argv)
    parts = [p.strip() for p in args.project_parts.split(",") if p.strip()]
    result = compute(args.cases, args.seed, args.quick, args.jobs, project_parts=parts,
                     progress=lambda s: print(s, file=sys.stderr, flush=True),
                     shaper=args.project_shaper)  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(result, default=_jsonable, indent=1), "utf-8")
    print(render(result))


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


if __name__ == "__main__":  # pragma: no cover
    main()
