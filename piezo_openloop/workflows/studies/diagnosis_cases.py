"""Per-case evidence of the diagnosis matrix (issue 28): why a miss misses.

For each case of one row (:func:`.diagnosis_matrix.case_diagnosis`): the names, the
model's own error and the effect's size (fractions of stroke), and, per iteration of
the search, every fitted candidate with its held-out score, whether it earns its place,
its evidence (test, statistic, present) and the note that stopped it; then the rerun.

Run: ``python -m piezo_openloop.workflows.studies.diagnosis_cases ROW [--seed S]
[--cases I,J,...]`` (development seeds only: not the report's 17).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from piezo_openloop.workflows.studies.diagnosis_matrix import case_diagnosis


def describe(row: str, seed: int, index: int) -> list[str]:
    """Text lines: one case's search, candidate by candidate (module docstring)."""
    d, case = case_diagnosis(row, seed, index)
    stroke = float(np.ptp(d.measured))
    own = float(d.model_error.get("holdout_rms_fraction", 0.0))
    size = float(getattr(case, "effect_rms_m", 0.0) or getattr(case, "ring_peak_m", 0.0))
    lines = [
        f"== {row} {index} ({case.plant.kind}): named {d.names or ['none']}; nuisance "
        f"{[e['name'] for e in d.nuisance]}; own error {own:.4f}, effect {size / stroke:.4f}, "
        f"noise {case.plant.noise_m / stroke:.5f} x stroke; floor {d.noise_floor_m:.3g} m"
    ]
    for k, tried in enumerate(d.iterations):
        for c in tried:
            if c.params is None:
                continue
            ev = c.evidence
            lines.append(
                f"  it{k} {c.name:22s} score {c.score:6.3f} crit {c.criterion_holdout:9.1f} "
                f"earns {int(c.earns_place)} ev[{ev.get('test', '-')}: "
                f"{float(ev.get('statistic', 0.0)):.3g} z {float(ev.get('z', 0.0)):.2g} "
                f"present {ev.get('present')}] {c.note[:110]}"
            )
    again = d.rerun or {}
    nan = float("nan")
    lines.append(
        f"  rerun: record {again.get('ratio', nan):.3f}; effects' part, written "
        f"{again.get('effect_ratio', nan):.3f}, fitted {again.get('effect_ratio_fitted', nan):.3f}"
        f"; halved {again.get('halved')}; why not {again.get('why_not', [])}"
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("row")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--cases", default="0,1,2,3,4,5")
    args = ap.parse_args(argv)
    for i in (int(s) for s in args.cases.split(",")):
        print("\n".join(describe(args.row, args.seed, i)), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover - manual run
    sys.exit(main())
