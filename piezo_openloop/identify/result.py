"""The identified model and its report (no ROS import)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.identify.checks import (
    PARTS,
)
from piezo_openloop.identify.selection import (
    format_table,
)


@dataclass
class IdentifiedModel:
    """Identified compensator models.

    params: nested dict for a ROS 2 params file (see the module docstring).
    fits: fit % (docs/models.md s.6) per identified part: hysteresis, creep, dynamics.
    details: per-part figures for the report (runs used, operator errors, ...).
    """

    params: dict[str, Any]
    fits: dict[str, float] = field(default_factory=dict)
    details: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def parts(self) -> tuple[str, ...]:
        """Identified parts, in chain order from the actuator."""
        keys = {"hysteresis": "hysteresis", "creep": "creep", "dynamics": "shaper"}
        return tuple(p for p in PARTS if keys[p] in self.params)

    def report(self) -> str:
        """Human-readable summary: runs used, fit %, key parameters (SI units)."""
        lines = ["identified model"]
        k = self.params.get("static_gain_m_per_v")
        if k is not None:
            lines.append(f"  static gain: {k:.6g} m/V ({k * 1e6:.4g} um/V)")
        for part in self.parts:
            d = self.details.get(part, {})
            fit = self.fits.get(part)
            head = f"  {part}:"
            if fit is not None:
                head += f" fit {fit:.2f} %"
            if d.get("runs"):
                head += f"  from {', '.join(d['runs'])}"
            lines.append(head)
            lines.extend(f"    {line}" for line in _part_summary(part, self.params, d))
        for note in self.details.get("notes", {}).get("items", []):
            lines.append(f"  note: {note}")
        return "\n".join(lines)


def _part_summary(part: str, params: Mapping[str, Any], d: Mapping[str, Any]) -> list[str]:
    out: list[str] = []
    if part == "hysteresis":
        h = params["hysteresis"]
        if h["type"] == "bouc_wen":
            out.append(
                f"model bouc_wen, b {h['b_per_v']:.4g} /V, g {h['g_per_v']:.4g} /V, "
                "quadratic output map"
            )
        else:
            pi = h.get("pi", h)
            inner = pi.get("pi", pi)  # a rate-dependent modified PI: the PI inside S
            n_ops = len(inner["thresholds"])
            line = f"model {h['type']}, {n_ops} operators"
            if inner is not pi:
                line += f", {len(pi['dead_zone']['thresholds']) - 1} one-sided dead zones"
            if h["type"] in ("shaped_pi", "generalized_pi"):
                line += f" x {len(h['knots']) // n_ops} knots"
            if h["type"] == "generalized_pi":
                c_u, c_d = h["curvature"]
                line += f", envelope curvature rising {c_u:.3g}, falling {c_d:.3g}"
            out.append(line)
        if d.get("operator_errors"):
            errs = ", ".join(f"{n}: {e * 1e6:.3g}" for n, e in d["operator_errors"].items())
            out.append(f"mean |error| (um) per operator count: {errs}")
        if "error_range_m" in d:
            lo, hi = d["error_range_m"]
            out.append(f"model error {lo * 1e6:.3g} .. {hi * 1e6:.3g} um")
        if d.get("record_start"):
            out.append(f"records start from: {d['record_start']}")
        if d.get("lag"):
            lag = d["lag"]
            out.append(
                f"rate-dependent lag: {lag['delay_samples']} samples, pole {lag['pole']:.3g}"
            )
        if d.get("held_out"):
            out.append("held-out selection (last samples of every record not fitted):")
            out.extend(f"  {line}" for line in format_table(d["held_out"]))
        if d.get("joint"):
            out.append("fitted jointly with creep and the linear part; held-out records, "
                       "largest error in % of stroke:")  # fmt: skip
            rows = sorted(d["joint"]["candidates"], key=lambda r: r["held_out_max_error_pct"])
            for row in rows[:10] + [r for r in rows[10:] if r["chosen"]]:
                mark = "  <- chosen" if row["chosen"] else ""
                out.append(f"  {row['label']:<44} {row['held_out_max_error_pct']:8.3f}{mark}")
            if d["joint"].get("setups"):
                out.append("records and frame (the simple method's PI, held-out error from rest):")
                for row in d["joint"]["setups"]:
                    mark = "  <- chosen" if row.get("chosen") else ""
                    what = f"{row['records']}, {row['frame']}"
                    out.append(f"  {what:<44} {row['held_out_from_rest_pct']:8.3f}{mark}")
        if d.get("sensor_offsets_m"):
            offs = ", ".join(f"{k}: {v * 1e6:.4g}" for k, v in d["sensor_offsets_m"].items())
            out.append(f"sensor offset (tare) per record, um: {offs}")
    elif part == "creep":
        c = params["creep"]
        gcr = c.get("gcr", {})
        if "lam" in d:
            out.append(f"log creep: gain {d['gain']:.4g} m/m, lam {d['lam']:.4g} per decade")
        elif "time_constants" in gcr:
            taus = ", ".join(f"{v:.3g}" for v in gcr["time_constants"])
            out.append(f"linear creep: a = {c['static_gain']:.4g} m/m, tau = {taus} s")
        if "dc_gain" in d:
            out.append(f"static gain of (hysteresis inverse + actuator): {d['dc_gain']:.4g} m/m")
        for r in d.get("held_out", []):
            mark = "  <- chosen" if r["chosen"] else ""
            out.append(
                f"held out ({r['form']}): fit train {r['fit_train_pct']:.3f} %, end of the "
                f"hold {r['fit_held_out_pct']:.3f} %{mark}"
            )
        if "measured_drift_m" in d:
            out.append(
                f"measured drift {d['measured_drift_m'] * 1e6:.4g} um over {d['hold_s']:.4g} s hold"
            )
    elif part == "dynamics":
        s = params["shaper"]
        if "modes" in d:
            modes = ", ".join(
                f"{m['f_hz']:.5g} Hz zeta {m['zeta']:.3g} share {sh:.2f}"
                + ("" if m["below_fs_over_8"] else " (above fs/8: left to the shaper's robustness)")
                for m, sh in zip(d["modes"], d["mode_shares"], strict=True)
            )
            out.append(
                f"linear part: dead time {d['delay_samples']} samples, lag "
                f"{d['lag_time_constant_s'] * 1e3:.3g} ms, modes {modes}"
            )
            if d.get("note"):
                out.append(f"note: {d['note']}")
        out.append(
            f"mode {s['wn'] / (2 * np.pi):.5g} Hz (wn {s['wn']:.5g} rad/s), zeta "
            f"{s['zeta']:.4g}; shaper {s['type']}"
        )
        if "sigma_wn" in d:
            out.append(
                f"1-sigma: {d['sigma_wn'] / (2 * np.pi):.3g} Hz, zeta {d['sigma_zeta']:.3g} "
                f"(fitted on {d.get('excitation', 'one step')})"
            )
        if "overshoot_pct" in d:
            out.append(f"gain {d['gain']:.4g} m/m, measured overshoot {d['overshoot_pct']:.3g} %")
    return out
