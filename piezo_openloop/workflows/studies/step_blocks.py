"""Which block loses the steps: the project's and the peer's chains swapped block by block
on one foreign actuator of the identification benchmark (issue 23; no ROS import).

One actuator (``--seed``, ``--case``: as :mod:`identification_benchmark` draws it) is
identified the project's way (the CLI's defaults) and the peer's
(:func:`piezo_openloop.identify.peer.identify_peer`).  Both params dicts go through the
chain on the benchmark's step train (:func:`identification_scoring.step_train`), and so
do the variants that take one block from the other method: the project without its
creep compensator, with the peer's hysteresis model, with the peer's shaper; the peer
with the project's creep compensator; and the project identified again with the
shortest creep time constant raised to ``--min-tau`` (s; the joint fit's
``MIN_CREEP_TAU_S``, default 0.02 s).  Printed per variant: overshoot (%) and residual
vibration (um) as the benchmark scores them (:func:`identification_scoring.step_metrics`),
and beside them the project's creep model against the actuator's true creep: the creep
compensator's Gcr step response sum_j w_j (1 - exp(-t / tau_j)) and the actuator's
lam K(t) at t = 2 ms .. 60 s after a step (per unit step).  ``--full``: also every metric
of :func:`identification_scoring.score` (the periodic references, the 60 s hold) for the
project, the peer and the project with the raised time constant.

    python -m piezo_openloop.workflows.studies.step_blocks --seed 1001 --case 10 --min-tau 0.1
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezo_openloop.identify.peer import identify_peer
from piezo_openloop.workflows.studies import identification_scoring as scoring
from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator, kelvin_voigt_kernel
from piezo_openloop.workflows.studies.foreign_plants import creep_kernel
from piezo_openloop.workflows.studies.identification_benchmark import (
    calibration_records,
    project_params,
)

CREEP_T_S = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.27, 1.0, 5.0, 60.0)


def step_scores(act: ForeignActuator, params: dict[str, Any]) -> tuple[float, float]:
    """(max overshoot %, max residual vibration um) of ``params`` on the step train."""
    ref, steps = scoring.step_train(act.stroke_m, act.fs)
    y = act.displacement(scoring.compensate(act, params, ref))
    span = scoring.shaper_span_s(params, act.fs)
    over, resid, _ = scoring.step_metrics(y, ref, steps, act.fs, act.modes_hz[0], span)
    return over, resid


def creep_responses(act: ForeignActuator, params: dict[str, Any]) -> dict[str, np.ndarray]:
    """{"model", "true"}: per-unit-step creep at ``CREEP_T_S`` of the params' Kelvin-Voigt
    Gcr and of the actuator."""
    t = np.asarray(CREEP_T_S)
    out = {"true": np.full(t.size, np.nan), "model": np.zeros(t.size)}
    gcr = params.get("creep", {}).get("gcr", {})
    if gcr.get("type") == "kelvin_voigt":
        w, tau = np.asarray(gcr["weights"]), np.asarray(gcr["time_constants"])
        out["model"] = np.sum(w[:, None] * -np.expm1(-t[None, :] / tau[:, None]), axis=0)
    c = act.creep
    if act.creep_law == "kelvin_voigt":
        k = kelvin_voigt_kernel(t, c["taus"], c["shares"])
    else:
        k = creep_kernel(t, act.creep_law, c["t0"], c["alpha"])
    out["true"] = c["lambda"] * k
    return out


def variants(seed: int, case: int, min_tau: float, full: bool = False) -> dict[str, Any]:
    """{variant: (overshoot %, residual um)}, the creep responses and the chosen classes
    for actuator ``case`` of ``seed`` (module docstring)."""
    from piezo_openloop.identify import joint

    act = ForeignActuator.random(np.random.default_rng([seed, case]), (1000.0, 10000.0))
    records = calibration_records(act, 1000 * seed + 10 * case)
    proj = project_params(records)
    if proj["params"] is None:
        raise SystemExit(f"step_blocks: the project's identification failed ({proj['error']})")
    p, q = proj["params"], identify_peer(records)
    table: dict[str, dict[str, Any]] = {"project": p, "peer": q}
    table["project, no creep"] = {k: v for k, v in p.items() if k != "creep"}
    table["project, peer's hysteresis"] = {**copy.deepcopy(p), "hysteresis": q["hysteresis"]}
    if "shaper" in q:
        table["project, peer's shaper"] = {**copy.deepcopy(p), "shaper": q["shaper"]}
    if "creep" in p:
        table["peer, project's creep"] = {**copy.deepcopy(q), "creep": p["creep"]}
    chosen = {"project": proj["details"]["hysteresis"]["joint"]["chosen"]}
    creep = {"project": creep_responses(act, p)}
    if min_tau != joint.MIN_CREEP_TAU_S:
        old = joint.MIN_CREEP_TAU_S
        joint.MIN_CREEP_TAU_S = float(min_tau)
        try:
            again = project_params(records)
        finally:
            joint.MIN_CREEP_TAU_S = old
        if again["params"] is not None:
            name = f"project, creep tau >= {min_tau:g} s"
            table[name] = again["params"]
            chosen[name] = again["details"]["hysteresis"]["joint"]["chosen"]
            creep[name] = creep_responses(act, again["params"])
    scores = {name: step_scores(act, params) for name, params in table.items()}
    sc = 1000 * seed + 10 * case + 5  # the benchmark's scoring seed
    every = {k: scoring.score(act, table[k], sc) for k in table if full and k in chosen}
    if full:
        every["peer"] = scoring.score(act, q, sc)
    return {"actuator": act.describe(), "scores": scores, "chosen": chosen, "creep": creep,
            "full": every}  # fmt: skip


def main(argv: Sequence[str] | None = None) -> None:  # pragma: no cover - the command
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1001)
    ap.add_argument("--case", type=int, default=10)
    ap.add_argument("--min-tau", type=float, default=0.1,
                    help="shortest creep time constant, second identification (s)")  # fmt: skip
    ap.add_argument("--full", action="store_true", help="also every benchmark metric")
    args = ap.parse_args(argv)
    res = variants(args.seed, args.case, args.min_tau, args.full)
    print(res["actuator"])
    print("| variant | overshoot % | residual um |\n|---|---|---|")
    for name, (over, resid) in res["scores"].items():
        print(f"| {name} | {over:.3g} | {resid:.3g} |")
    print("chosen: " + "; ".join(f"{k}: {v}" for k, v in res["chosen"].items()))
    print("creep per unit step at t (s) = " + ", ".join(f"{t:g}" for t in CREEP_T_S))
    true = next(iter(res["creep"].values()))["true"]
    print("  actuator: " + " ".join(f"{v:.4f}" for v in true))
    for name, c in res["creep"].items():
        print(f"  {name}: " + " ".join(f"{v:.4f}" for v in c["model"]))
    for name, m in res["full"].items():
        print(f"{name}: " + ", ".join(f"{k} {m[k]:.3g}" for k in scoring.METRICS))


if __name__ == "__main__":  # pragma: no cover
    main()
