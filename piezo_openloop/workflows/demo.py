"""The main job (``make demo`` / ``piezo-openloop demo``): the open-loop baseline and the
compensated chain on the simulated bimorph actuator, both through the node graph and
recorded to bags, compared side by side, with plots.

1. the models, each labelled by its hysteresis structure against the plant's: the
   headline is a model whose structure the plant does not have (the shipped
   ``config/models/PRESET_shaped_pi.yaml``: shaped PI on the Bouc-Wen bimorph plant),
   beside it the shipped ``config/models/PRESET.yaml`` (``make models``; for the bimorph
   its class, chosen on held-out data, is ``bouc_wen``, the plant's own structure: the
   best case); with ``--reidentify`` both are identified again from the identification
   experiments run offline on the plant preset (another noise seed than the graph runs;
   :mod:`piezo_openloop.workflows.experiments`,
   :func:`piezo_openloop.workflows.default_model.identify_preset`), with progress lines;
2. every scenario runs through the seven-node graph with all stages bypassed
   (V = y_r / k_static) and with the full chain of each model;
3. the headline figures of docs/models.md s.6 are tabulated and plotted.  The scenarios
   are out of sample (no identification record is a 20..100 um triangle), except the
   40 um step, the identification's kind of step at another size.  The triangle is
   scored over the whole run and, beside it, from :data:`TRANSIENT_S` on: the jump from
   rest to the triangle's 20 um start rings the 500 Hz mode in every run (about
   +-17 um, unshaped in the baseline), which is the step's figure, not the triangle's.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.identify import read_model, write_model
from piezo_openloop.io import RunData, load_run
from piezo_openloop.params.files import load_params
from piezo_openloop.params.resources import config_dir
from piezo_openloop.plant.presets import preset_path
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


#: the triangle's figures are also given from this time on (s): the jump from rest to
#: the triangle's start rings first (module docstring)
TRANSIENT_S = 0.1


def _triangle_figures(t, y, r, suffix: str) -> dict[str, float]:
    lo, hi = metrics.error_range(y, r)
    out = {
        f"error_min_um{suffix}": lo * 1e6,
        f"error_max_um{suffix}": hi * 1e6,
        f"error_pct_stroke{suffix}": 100.0 * max(abs(lo), abs(hi)) / STROKE_M,
    }
    for name, (a, b) in metrics.branch_error_ranges(r, y - r).items():
        out[f"{name}_max_abs_um{suffix}"] = 1e6 * max(abs(a), abs(b))
    return out


def figures(run: RunData, scenario: str) -> dict[str, float]:
    """The headline figures of one recorded run (SI units, % where named).  The
    triangle's: over the whole run, and with the suffix ``_from_0.1s`` from
    :data:`TRANSIENT_S` on (module docstring)."""
    t, y, r = run.time, run.displacement, run.reference
    out: dict[str, float] = {}
    if scenario == "triangle":
        out.update(_triangle_figures(t, y, r, ""))
        keep = t >= TRANSIENT_S
        out.update(_triangle_figures(t[keep], y[keep], r[keep], f"_from_{TRANSIENT_S:g}s"))
    else:
        t_step = SCENARIOS["step"]["start_time_s"]
        out["overshoot_pct"] = metrics.overshoot_percent(t, y, t_step=t_step)
        out["settling_ms"] = 1e3 * metrics.settling_time(t, y, band=0.02, t_step=t_step)
        out["final_error_um"] = 1e6 * float(np.mean(y[-50:] - r[-50:]))
    return out


#: the shipped model files the demo runs, headline candidate first
MODEL_FILES = ("{preset}_shaped_pi.yaml", "{preset}.yaml")
#: a model's hysteresis class that is the plant's ``hysteresis.model``
PLANT_CLASS = {"bouc_wen": "bouc_wen"}


def structure_label(model_params, preset: str) -> tuple[str, bool]:
    """(label, own): the model's hysteresis class and whether it is the plant preset's
    own hysteresis structure (``plant.hysteresis.model`` of config/plants/PRESET.yaml)."""
    kind = str(model_params.get("hysteresis", {}).get("type", "none"))
    plant = str(load_params(preset_path(preset))["plant"]["hysteresis"]["model"])
    own = PLANT_CLASS.get(kind) == plant
    what = "the plant's own structure: best case" if own else "a structure the plant does not have"
    return f"{kind} ({what})", own


def shipped_models(preset: str) -> list[Path]:
    """The shipped model files of ``preset`` that exist, in :data:`MODEL_FILES` order."""
    folder = config_dir() / "models"
    return [
        folder / n.format(preset=preset)
        for n in MODEL_FILES
        if (folder / n.format(preset=preset)).is_file()
    ]


def _plots(out: Path, runs: dict[tuple[str, str], RunData], modes: list[str]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = dict(zip(modes, ("C3", "C0", "C2", "C1"), strict=False))
    paths = []
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for mode in modes:
        run = runs[("triangle", mode)]
        err = 1e6 * (run.displacement - run.reference)
        ax[0].plot(run.time, err, styles[mode], label=mode, lw=0.8)
        ax[1].plot(1e6 * run.reference, 1e6 * run.displacement, styles[mode], label=mode, lw=0.8)
    ax[0].set(xlabel="time (s)", ylabel="tracking error (um)", title="0.1 Hz triangle")
    ax[1].plot([20, 20 + 1e6 * STROKE_M], [20, 20 + 1e6 * STROKE_M], "k:", lw=0.8)
    ax[1].set(xlabel="reference (um)", ylabel="displacement (um)", title="hysteresis loop")
    for a in ax:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / "triangle.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for mode in modes:
        run = runs[("step", mode)]
        sel = run.time < 0.2
        ax.plot(1e3 * run.time[sel], 1e6 * run.displacement[sel], styles[mode], label=mode)
    run = runs[("step", modes[0])]
    sel = run.time < 0.2
    ax.plot(1e3 * run.time[sel], 1e6 * run.reference[sel], "k:", label="reference")
    ax.set(xlabel="time (ms)", ylabel="displacement (um)", title="40 um step")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / "step.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _models(out: Path, preset: str, reidentify: bool, say) -> list[tuple[str, Path]]:
    """(label, model file in ``out``) per model, the headline (a structure the plant
    does not have) first: the shipped files, or identified again."""
    import shutil

    files: list[Path] = []
    shipped = shipped_models(preset)
    if shipped and not reidentify:
        for src in shipped:
            say(f"1/3 model: the shipped {src} (--reidentify fits it again)")
            files.append(out / f"model_{src.stem}.yaml")
            shutil.copyfile(src, files[-1])
    else:
        for kind in ("shaped_pi", "auto"):
            say(f"1/3 identification ({kind}) on the simulated actuator (offline) ...")
            model = identify_preset(preset, lambda text: say(f"    {text}"), kind)
            files.append(out / f"model_{kind}.yaml")
            write_model(model, files[-1])
            print(model.report())
            print(f"    model written to {files[-1]}")
    labelled = [(structure_label(read_model(f).params, preset), f) for f in files]
    labelled.sort(key=lambda item: item[0][1])  # a foreign structure first: the headline
    return [(label, f) for (label, _), f in labelled]


def comparison_text(rows, modes: list[str], labels: list[str]) -> str:
    """The comparison table: one column per mode (baseline, then each model), the
    models' structures and the scoring above it."""
    head = [
        "models (hysteresis structure against the plant's Bouc-Wen; the first is the headline):",
        *(f"  {m}: {label}" for m, label in zip(modes[1:], labels, strict=True)),
        "sample: the triangle (20..100 um, 0.1 Hz) is out of sample; the 40 um step is the "
        "identification's kind of step, another size.",
        f"triangle figures: over the whole run, and from {TRANSIENT_S:g} s on (suffix "
        f"_from_{TRANSIENT_S:g}s): the jump from rest to the 20 um start rings the mode first.",
        "",
    ]
    table = [f"{'scenario':10s} {'figure':30s}" + "".join(f" {m:>14s}" for m in modes)]
    table += [f"{s:10s} {k:30s}" + "".join(f" {v:14.3f}" for v in values) for s, k, values in rows]
    return "\n".join(head + table)


def run_demo(
    out: str | Path | None = None, preset: str = "bimorph", reidentify: bool = False
) -> Path:
    """The demo (module docstring).  The models are the shipped ones
    (``config/models/PRESET_shaped_pi.yaml`` and ``PRESET.yaml``, what ``make models``
    writes) unless ``reidentify`` or there are none; then they are identified here, with
    progress lines."""
    import time

    started = time.monotonic()

    def say(text: str) -> None:
        print(f"[{time.monotonic() - started:7.1f} s] {text}", flush=True)

    out = Path(out) if out else Path("demo_output") / datetime.now().strftime("%Y%m%d_%H%M%S")
    out.mkdir(parents=True, exist_ok=False)
    print(f"demo output folder: {out}")
    models = _models(out, preset, reidentify, say)
    modes = ["baseline"]
    for label, _ in models:  # the class names the column (and the bags), once each
        kind = label.split(" ", 1)[0]
        modes.append(kind if kind not in modes else f"{kind}_{len(modes)}")
    plan = [("baseline", None)] + [(m, f) for m, (_, f) in zip(modes[1:], models, strict=True)]
    say("2/3 node graph runs (seven processes, lockstep pacing) ...")
    runs: dict[tuple[str, str], RunData] = {}
    for scenario, spec in SCENARIOS.items():
        for mode, model in plan:
            stages = BYPASS if model is None else {s: {"model_file": str(model)} for s in BYPASS}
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
        per_mode = [figures(runs[(scenario, m)], scenario) for m in modes]
        for key in per_mode[0]:
            rows.append((scenario, key, [f[key] for f in per_mode]))
    text = comparison_text(rows, modes, [label for label, _ in models])
    print(text)
    (out / "comparison.txt").write_text(text + "\n", encoding="utf-8")
    for p in _plots(out, runs, modes):
        print(f"    plot: {p}")
    print(f"everything is in {out}")
    return out
