"""The main job (``make demo`` / ``piezo-openloop demo``): the open-loop baseline and the
compensated chain on the simulated bimorph actuator, both through the node graph and
recorded to bags, compared side by side, with plots.

1. the model: the shipped ``config/models/PRESET.yaml`` (``make models``); with
   ``--reidentify`` the identification experiments run offline on the plant preset
   (with another noise seed than the graph runs) and the models are fitted from them
   (:mod:`piezo_openloop.experiments`, :func:`piezo_openloop.identify.identify_model`),
   with progress lines;
2. every scenario runs twice through the seven-node graph: all stages bypassed
   (V = y_r / k_static), and the full chain with the identified model;
3. the headline figures of docs/models.md s.6 are tabulated and plotted.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.identify import write_model
from piezo_openloop.io import RunData, load_run
from piezo_openloop.params.resources import config_dir
from piezo_openloop.workflows.default_model import identify_preset
from piezo_openloop.workflows.experiments import BYPASS

STROKE_M = 80e-6
# The triangle runs from 20 um to 100 um: a unipolar 0..90 V driver cannot pull the
# loaded actuator back to 0 um (its falling branch sits near 20 um at 0 V), so a
# compensated triangle down to 0 would measure the driver's limit, not the compensator.
SCENARIOS = {
    "triangle": {
        "type": "triangle",
        "amplitude_m": STROKE_M,
        "offset_m": 20e-6,
        "frequency_hz": 0.1,
        "start_time_s": 0.0,
        "duration_s": 10.0,
    },
    "step": {"type": "step", "amplitude_m": 40e-6, "start_time_s": 0.1, "duration_s": 1.0},
}


def figures(run: RunData, scenario: str) -> dict[str, float]:
    """The headline figures of one recorded run (SI units, % where named)."""
    t, y, r = run.time, run.displacement, run.reference
    out: dict[str, float] = {}
    if scenario == "triangle":
        # from 0.1 s on: the jump to the 20 um start of the triangle rings first
        keep = t >= 0.1
        t, y, r = t[keep], y[keep], r[keep]
        err = y - r
        lo, hi = metrics.error_range(y, r)
        out["error_min_um"], out["error_max_um"] = lo * 1e6, hi * 1e6
        out["error_pct_stroke"] = 100.0 * max(abs(lo), abs(hi)) / STROKE_M
        br = metrics.branch_error_ranges(r, err)
        for name, (a, b) in br.items():
            out[f"{name}_max_abs_um"] = 1e6 * max(abs(a), abs(b))
    else:
        t_step = SCENARIOS["step"]["start_time_s"]
        out["overshoot_pct"] = metrics.overshoot_percent(t, y, t_step=t_step)
        out["settling_ms"] = 1e3 * metrics.settling_time(t, y, band=0.02, t_step=t_step)
        out["final_error_um"] = 1e6 * float(np.mean(y[-50:] - r[-50:]))
    return out


def _plots(out: Path, runs: dict[tuple[str, str], RunData]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for mode, style in (("baseline", "C3"), ("compensated", "C0")):
        run = runs[("triangle", mode)]
        ax[0].plot(run.time, 1e6 * (run.displacement - run.reference), style, label=mode, lw=0.8)
        ax[1].plot(1e6 * run.reference, 1e6 * run.displacement, style, label=mode, lw=0.8)
    ax[0].set(xlabel="time (s)", ylabel="tracking error (um)", title="0.1 Hz triangle")
    ax[1].plot([20, 20 + 1e6 * STROKE_M], [20, 20 + 1e6 * STROKE_M], "k:", lw=0.8)
    ax[1].set(xlabel="reference (um)", ylabel="displacement (um)", title="hysteresis loop")
    for a in ax:
        a.legend()
        a.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / "triangle.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for mode, style in (("baseline", "C3"), ("compensated", "C0")):
        run = runs[("step", mode)]
        sel = run.time < 0.2
        ax.plot(1e3 * run.time[sel], 1e6 * run.displacement[sel], style, label=mode)
    run = runs[("step", "baseline")]
    ax.plot(
        1e3 * run.time[run.time < 0.2], 1e6 * run.reference[run.time < 0.2], "k:", label="reference"
    )
    ax.set(xlabel="time (ms)", ylabel="displacement (um)", title="40 um step")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / "step.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def run_demo(
    out: str | Path | None = None, preset: str = "bimorph", reidentify: bool = False
) -> Path:
    """The demo (module docstring).  The model is the shipped one
    (``config/models/PRESET.yaml``, what ``make models`` writes) unless ``reidentify``
    or there is none; then it is identified here, with progress lines."""
    import shutil
    import time

    started = time.monotonic()

    def say(text: str) -> None:
        print(f"[{time.monotonic() - started:7.1f} s] {text}", flush=True)

    out = Path(out) if out else Path("demo_output") / datetime.now().strftime("%Y%m%d_%H%M%S")
    out.mkdir(parents=True, exist_ok=False)
    print(f"demo output folder: {out}")
    model_file = out / "model.yaml"
    shipped = config_dir() / "models" / f"{preset}.yaml"
    if shipped.is_file() and not reidentify:
        say(f"1/3 model: the shipped {shipped} (--reidentify fits it again)")
        shutil.copyfile(shipped, model_file)
    else:
        say("1/3 identification experiments on the simulated actuator (offline) ...")
        model = identify_preset(preset, progress=lambda text: say(f"    {text}"))
        write_model(model, model_file)
        print(model.report())
        print(f"    model written to {model_file}")
    say("2/3 node graph runs (seven processes, lockstep pacing) ...")
    runs: dict[tuple[str, str], RunData] = {}
    for scenario, spec in SCENARIOS.items():
        for mode in ("baseline", "compensated"):
            stages = (
                BYPASS
                if mode == "baseline"
                else {s: {"model_file": str(model_file)} for s in BYPASS}
            )
            overrides = {
                **stages,
                "reference_generator": {"pacing": "lockstep", "scenario": spec},
                "plant_simulator": {"preset": preset},
            }
            run = resolve_run("default", None, overrides)
            bag = out / f"{scenario}_{mode}"
            result = run_graph(run, bag, scenario_name=scenario)
            runs[(scenario, mode)] = load_run(bag).drop_missing(("reference",))
            print(f"    {bag} ({result.wall_s:.1f} s)")
    say("3/3 comparison")
    rows = []
    for scenario in SCENARIOS:
        base, comp = (
            figures(runs[(scenario, "baseline")], scenario),
            figures(runs[(scenario, "compensated")], scenario),
        )
        for key in base:
            rows.append((scenario, key, base[key], comp[key]))
    table = [f"{'scenario':10s} {'figure':22s} {'baseline':>12s} {'compensated':>12s}"]
    table += [f"{s:10s} {k:22s} {b:12.3f} {c:12.3f}" for s, k, b, c in rows]
    text = "\n".join(table)
    print(text)
    (out / "comparison.txt").write_text(text + "\n", encoding="utf-8")
    for p in _plots(out, runs):
        print(f"    plot: {p}")
    print(f"everything is in {out}")
    return out
