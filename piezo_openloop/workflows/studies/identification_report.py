"""Markdown of the identification benchmark (issue 23; computed by ``identification_benchmark``).

Every figure is out of sample (references not in the calibration plan) on foreign
structures (actuators the project did not build); failures are +inf (shown as "fail"),
never dropped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from piezo_openloop.workflows.studies.identification_scoring import PERIODIC

#: the issue's targets (out of sample, over the actuators); single-number targets are
#: judged on the median, the worst is shown beside it
TARGETS = {"periodic_median_pct": 1.0, "periodic_worst_pct": 2.0, "overshoot_pct": 2.0,
           "residual_vs_baseline": 0.1, "drift_um": 0.1, "better_than_peer_share": 0.9,
           "wn_rel": 0.02, "zeta_rel": 0.2, "sigma_coverage": 0.6}  # fmt: skip
LABELS = {
    **{m: f"{m}: max error, % of ref. stroke, t > 20 ms" for m in PERIODIC},
    "overshoot_pct": "step train: overshoot vs settled mean, %, max over steps",
    "residual_um": "step train: residual vibration RMS, um, max over steps",
    "drift_um": "60 s hold: |drift| over the last 55 s, um",
}


def _f(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "n/a"
    if not np.isfinite(x):
        return "fail"
    return f"{x:.{digits}g}"


def _met(ok: bool) -> str:
    return "met" if ok else "**missed**"


def render(result: dict[str, Any]) -> str:
    """The benchmark as markdown: summary table, targets, dynamics, CPU, per actuator."""
    s = result["summary"]
    n = s["n"]
    hold = "8 s hold: |drift| over the last 3 s" if result["quick"] else None
    lines = [
        f"### Identification on foreign actuators (out of sample, foreign structure; "
        f"{n} actuators, seed {result['seed']}{', quick' if result['quick'] else ''})",
        "",
        f"Project: identify_model with the CLI's defaults, parts "
        f"{', '.join(result.get('project_parts', ['hysteresis', 'creep', 'dynamics']))}.",
        "",
        "Median / worst over the actuators; a failed identification counts as fail (+inf).",
        "",
        "| reference (what is scored) | baseline V = y/k | peer | project | target |",
        "|---|---|---|---|---|",
    ]
    for m, row in s["table"].items():
        label = hold + ", um" if (hold and m == "drift_um") else LABELS[m]
        target = {"overshoot_pct": "<= 2 %", "drift_um": "<= 0.1 um",
                  "residual_um": "<= baseline / 10"}.get(m, "<= 1.0 / 2.0 %")  # fmt: skip
        cells = [f"{_f(row[k][0])} / {_f(row[k][1])}" for k in ("baseline", "peer", "project")]
        lines.append(f"| {label} | {' | '.join(cells)} | {target} |")
    d = s["dynamics"]
    lines += ["", f"Dynamics, first mode below fs/8 ({d['cases_below_fs8']} of {n} actuators), "
              "|relative error| median / worst:", ""]  # fmt: skip
    for meth in ("peer", "project"):
        wn, ze = d[f"{meth}_wn_rel_err"], d[f"{meth}_zeta_rel_err"]
        lines.append(f"- {meth}: wn {_f(100 * wn[0])} / {_f(100 * wn[1])} %, "
                     f"zeta {_f(100 * ze[0])} / {_f(100 * ze[1])} %")  # fmt: skip
    cov = d["coverage"]
    lines.append(
        f"- project 1-sigma covers the truth: wn {cov['wn'][0]} of {cov['wn'][1]}, "
        f"zeta {cov['zeta'][0]} of {cov['zeta'][1]} (target >= 60 %)"
    )
    t = TARGETS
    tab = s["table"]
    per_med = max(tab[m]["project"][0] for m in PERIODIC)
    per_worst = max(tab[m]["project"][1] for m in PERIODIC)
    better, _ = s["better_than_peer"]
    ratio = s["residual_vs_baseline"]["project"]
    checks = [
        ("periodic: the worst reference's median <= 1.0 %", per_med <= t["periodic_median_pct"]),
        ("periodic: worst <= 2.0 %", per_worst <= t["periodic_worst_pct"]),
        ("overshoot median <= 2 %", tab["overshoot_pct"]["project"][0] <= t["overshoot_pct"]),
        (f"residual vibration: median project / baseline {_f(ratio)} <= 0.1",
         ratio <= t["residual_vs_baseline"]),
        ("|drift| median <= 0.1 um", tab["drift_um"]["project"][0] <= t["drift_um"]),
        (f"better than the peer on every reference: {better} of {n} (>= 90 %)",
         better >= t["better_than_peer_share"] * n),
        ("wn within 2 % (median)", d["project_wn_rel_err"][0] <= t["wn_rel"]),
        ("zeta within 20 % (median)", d["project_zeta_rel_err"][0] <= t["zeta_rel"]),
        ("1-sigma coverage of wn >= 60 %",
         cov["wn"][1] > 0 and cov["wn"][0] >= t["sigma_coverage"] * cov["wn"][1]),
    ]  # fmt: skip
    lines += ["", "Targets (issue 23), the project:", ""]
    lines += [f"- {text}: {_met(ok)}" for text, ok in checks]
    cpu, plan = np.array(s["cpu_identify_s"]), np.array(s["plan_s"])
    case_cpu = np.array([c.get("cpu_case_s", np.nan) for c in result["cases"]])
    lines += [
        "",
        f"Peer better than the baseline on every periodic reference: "
        f"{s['peer_better_than_baseline_periodic']} of {n}.  "
        f"Project identifications that failed: {len(s['project_failures'])} of {n}.",
        f"CPU of identify_model per actuator (process time): median {np.median(cpu):.1f} s, "
        f"max {np.max(cpu):.1f} s; the plan's actuator time {np.median(plan):.0f} s "
        f"(median); per actuator (records, three identifications, scoring) median "
        f"{np.median(case_cpu):.1f} s, max {np.max(case_cpu):.1f} s; the whole benchmark "
        f"{result['cpu_total_s']:.0f} s of CPU.",
        "",
        "| # | actuator (* mode above fs/8) | periodic max %: baseline / peer / project "
        "| overshoot % | residual um | project error |",
        "|---|---|---|---|---|---|",
    ]
    for i, c in enumerate(result["cases"]):
        mm = {k: c["methods"][k]["metrics"] for k in ("baseline", "peer", "project")}
        per = " / ".join(_f(max(mm[k][p] for p in PERIODIC)) for k in mm)
        ov = " / ".join(_f(mm[k]["overshoot_pct"]) for k in mm)
        rv = " / ".join(_f(mm[k]["residual_um"]) for k in mm)
        err = c["methods"]["project"]["error"] or ""
        err = err if len(err) < 160 else err[:157] + "..."
        lines.append(f"| {i} | {c['actuator']} | {per} | {ov} | {rv} | {err} |")
    return "\n".join(lines) + "\n"
