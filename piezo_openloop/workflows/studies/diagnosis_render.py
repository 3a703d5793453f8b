"""Markdown of the diagnosis matrix (:mod:`.diagnosis_matrix`): the confusion matrix,
hit rates by plant kind and effect size, the rerun table, the reference anchor, the
real records and the compensation rerun."""

from __future__ import annotations

from typing import Any

import numpy as np

from piezo_openloop.workflows.studies.foreign_plants import RINGING_ROW

EXPECTED = {RINGING_ROW: "vibration"}  # the name a row's hidden effect should get


def expected(row: str) -> str:
    """The column that is a hit on ``row`` (the row itself, ``vibration`` for ringing;
    a pair row ``a+b``: its first effect, the column in bold)."""
    return EXPECTED.get(row, row.split("+")[0])


def is_hit(row: str, names: list[str]) -> bool:
    """Whether ``names`` (in order) is a hit on ``row``: the expected name first, nothing
    named on the null, and for a pair row ``a+b`` both named (in any order)."""
    if "+" in row:
        return set(row.split("+")) <= set(names)
    return (names[:1] or ["none"]) == [expected(row)]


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
    pairs = [r for r in figures["rows"] if "+" in r]
    for r in pairs:
        lines += [
            "",
            f"Row `{r}` (issue 28: pairs are both found): the measured run has both effects "
            "on, each 5..40 x the sensor noise (`workflows/studies/foreign_pairs.py`); a hit "
            "names both (the hit rate; the row's cells count the first name).",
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
    return f"{sum(is_hit(row, c['names']) for c in cases)}/{len(cases)}"


def render_rerun(figures: dict) -> list[str]:
    """Markdown lines: per row, of the cases whose first name is right, how many have
    the held-out residual of the named effects' part halved by the rerun with the model
    file as written (and by the fitted augmentation), the median ratios there and on
    the whole record (the chain's stages only); and the cases with an unexplained
    disagreement window."""
    lines = [
        "Rerun with the augmented model (issue 28: a name shrinks the gap), cases whose "
        "first name is right: held-out RMS (on the events' windows when every named effect "
        "is a local event's, else the record) of the named effects' part of the residual "
        "(as they were judged: within each hold, beyond a refit of the static model; "
        "`diagnose/disagreement.py: effect_part`; the model's own static error is a level "
        "per hold that no named effect touches) at most half the nominal model's, with the "
        "model file as written (`--out-model`, its `diagnosed.*` sections run forward) and "
        "with the fitted augmentation; medians of that ratio; the median ratio on the whole "
        "record with the chain's stages only; cases with an unexplained disagreement window "
        "(any row).",
        "",
        "| hidden | right | halved, as written | halved, fitted | median ratio, written / "
        "fitted | median ratio, whole record | unexplained windows |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in figures["rows"]:
        cs = [c for c in figures["cases"] if c["row"] == r]
        right = [c for c in cs if c.get("right")] if r != "none" else []
        unexplained = sum(1 for c in cs if c.get("unexplained"))
        if not right:
            lines.append(f"| {r} | 0 | - | - | - | - | {unexplained}/{len(cs)} |")
            continue
        w = sum(c["halved"] for c in right)
        f = sum(c["effect_ratio_fitted"] <= 0.5 for c in right)
        mw = np.nanmedian([c["effect_ratio"] for c in right])
        mf = np.nanmedian([c["effect_ratio_fitted"] for c in right])
        mr = np.nanmedian([c["rerun_ratio"] for c in right])
        lines.append(
            f"| {r} | {len(right)} | {w}/{len(right)} | {f}/{len(right)} | "
            f"{mw:.2f} / {mf:.2f} | {mr:.2f} | {unexplained}/{len(cs)} |"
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
