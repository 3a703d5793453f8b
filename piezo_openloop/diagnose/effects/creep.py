"""``creep``: slow drift after the steps of the drive (log time since the step)."""

from __future__ import annotations

import numpy as np

from piezo_openloop.core.creep import KelvinVoigtCreep
from piezo_openloop.diagnose.effects.base import (
    SAMPLES_PER_CREEP_TAU,
    Effect,
    Record,
)
from piezo_openloop.diagnose.events import find_steps
from piezo_openloop.diagnose.evidence import CORR_PRESENT, Z_PRESENT, creep_signature

ELEMENTS_PER_DECADE = 3  # Kelvin-Voigt elements per decade of the creep band
CREEP_SPAN_FACTOR = 10.0  # the creep band may reach this many record durations


class Creep(Effect):
    """Slow drift after steps: a log-uniform band of Kelvin-Voigt elements added to the
    creep model (docs/models.md s.3: the log law d0 (1 + lam log10(t / t0)) of the bimorph
    paper is a relaxation spectrum uniform in log tau; in the cantilever paper's form
    y_c = (a + Gcr)[u], u the static model output about rest, m).

    Three parameters: the creep rate ``lambda_per_decade`` (displacement gained per decade
    of time, per unit of the static step; one sign for every element, so the drift always
    follows (or, for an over-estimated nominal creep, opposes) the step) and the band
    ``t_start_s`` .. ``t_end_s`` holding ``ELEMENTS_PER_DECADE`` equally weighted elements.
    ``t_start_s`` is at least :func:`fastest_creep_time_constant` (above the sample
    period and the mechanical and electrical time scales, where a creep element would
    be a gain or a lag) and the band spans at least one decade (a drift, not a second
    gain).  The rate is fitted by least squares for each band of a grid.  Available only
    when the drive has steps: the drift within its holds is the signature.  Written into
    the ``creep`` section (the creep compensator uses it).
    """

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "creep"
    stage = "creep"
    summary = "drift that follows log time since the last step"
    not_compensable = "the model's creep section is not a Kelvin-Voigt linear creep"
    action = (
        "identify the creep again as a linear (Kelvin-Voigt) model: `identify --parts creep "
        "--option creep_form=linear` on a step record whose hold lasts at least ten times "
        "the band's t_start_s"
    )

    def nominal(self, x, rec):
        return rec.predictor.creep(x)

    def _grid(self, rec: Record) -> np.ndarray | None:
        """Candidate time constants (s): log-spaced from the fastest allowed on."""
        lo = max(rec.fast_time_constant_s, SAMPLES_PER_CREEP_TAU * rec.sample_period)
        hi = CREEP_SPAN_FACTOR * rec.duration
        if rec.duration < 10.0 * lo:  # not a decade of drift to see
            return None
        n = int(np.ceil(ELEMENTS_PER_DECADE * np.log10(hi / lo))) + 1
        return np.geomspace(lo, hi, n)

    def available(self, rec):
        if find_steps(rec.v).size == 0:
            # its drift at a constant drive is creep's signature (evidence.creep_signature);
            # on a drive that always moves, a bank of slow elements is one more lag or
            # loop shape, which the model's own error on a new signal also draws
            return "no steps in the drive: no hold to show creep's drift"
        return None if self._grid(rec) is not None else "record too short for creep"

    def apply(self, x, params, rec):
        u = x - x[0]
        bank = KelvinVoigtCreep(
            float(params["instantaneous_gain"]),
            params["weights"],
            params["time_constants"],
            rec.sample_period,
        )
        return self.nominal(x, rec) + bank.process(u)

    def n_params(self, params):
        return 4  # rate, t_start, t_end, reference time

    fit_local = True  # the drift's shape within the event units, then its level

    def fit(self, x, tail, rec):
        taus = self._grid(rec)
        if taus is None:
            return None
        u = x - x[0]
        base = tail(self.nominal(x, rec))
        zero = tail(np.zeros_like(x))
        raw = np.column_stack(
            [
                tail(KelvinVoigtCreep(0.0, [1.0], [tau], rec.sample_period).process(u)) - zero
                for tau in taus
            ]
        )
        cols = rec.centred(raw)
        col_u = rec.centred(tail(u) - zero)
        cum = np.concatenate([np.zeros((cols.shape[0], 1)), np.cumsum(cols, axis=1)], axis=1)
        target = rec.centred(rec.y - base)
        n_dec = int(ELEMENTS_PER_DECADE)
        starts = np.nonzero(taus <= 0.1 * rec.duration)[0]
        # the band reaches past the record: creep still drifts at its end (a band that
        # settles inside the record is a gain and a lag, not creep)
        first_end = int(np.searchsorted(taus, rec.duration)) + 1
        best: tuple[float, int, int, float, float] | None = None
        for i in starts:
            refs = taus[i : i + 2 * n_dec + 1]
            refs = refs[refs <= 0.1 * rec.duration]
            for j in range(max(i + n_dec + 1, first_end), taus.size + 1):
                band = taus[i:j]
                for t_ref in refs:
                    g = float(np.sum(-np.expm1(-t_ref / band)))
                    phi = cum[:, j] - cum[:, i] - g * col_u
                    den = float(phi @ phi)
                    if den <= 0:
                        continue
                    w = float(phi @ target) / den
                    e = target - w * phi
                    sse = float(e @ e)
                    if best is None or sse < best[0]:
                        best = (sse, int(i), int(j), w, float(t_ref))
        if best is None:
            return None
        _, i, j, w, t_ref = best
        if rec.local and rec.units is not None:
            # the shape came from the drift within the event units, where the level
            # (t_ref) does not show: choose t_ref on the levels, the rate kept
            t_ref = self._reference_time(raw, tail(u) - zero, rec.y - base, taus, i, j, w, rec)
        band = taus[i:j]
        g = float(np.sum(-np.expm1(-t_ref / band)))
        return {
            "lambda_per_decade": float(w * ELEMENTS_PER_DECADE),
            "t_start_s": float(band[0]),
            "t_end_s": float(band[-1]),
            "reference_time_s": t_ref,
            "instantaneous_gain": float(-w * g),
            "time_constants": [float(t) for t in band],
            "weights": [float(w)] * int(band.size),
        }

    @staticmethod
    def _reference_time(raw, col_u, target, taus, i, j, w, rec) -> float:
        """t_ref (s) of the band taus[i:j] with rate w that fits the levels best (the
        uncentred training samples): the time after a step at which the creep model is
        at the static model's level."""
        raw, col_u, target = raw[rec.train], col_u[rec.train], target[rec.train]
        band_sum = raw[:, i:j].sum(axis=1)
        # from one sample (the drift starts with the step) to a tenth of the record
        lo, hi = rec.sample_period, max(0.1 * rec.duration, 2 * rec.sample_period)
        refs = np.geomspace(lo, hi, int(np.ceil(ELEMENTS_PER_DECADE * np.log10(hi / lo))) + 1)
        sse = []
        for t_ref in refs:
            g = float(np.sum(-np.expm1(-t_ref / taus[i:j])))
            e = target - w * (band_sum - g * col_u)
            sse.append(float(e @ e))
        return float(refs[int(np.argmin(sse))])

    def write(self, model, params, rec):
        creep = model.get("creep")
        if creep is None:
            model["creep"] = {
                "type": "linear",
                "static_gain": 1.0 + float(params["instantaneous_gain"]),
                "gcr": {
                    "type": "kelvin_voigt",
                    "static_gain": 0.0,
                    "weights": [float(w) for w in params["weights"]],
                    "time_constants": [float(t) for t in params["time_constants"]],
                    "sample_period": rec.sample_period,
                },
            }
            return "creep"
        gcr = creep.get("gcr", {})
        if creep.get("type") == "linear" and gcr.get("type") == "kelvin_voigt":
            creep["static_gain"] = float(creep["static_gain"]) + float(params["instantaneous_gain"])
            gcr["weights"] = [float(w) for w in gcr["weights"]] + list(params["weights"])
            gcr["time_constants"] = [float(t) for t in gcr["time_constants"]] + list(
                params["time_constants"]
            )
            return "creep"
        return super().write(model, params, rec)

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        out = creep_signature(t, v, r)
        lam = float((params or {}).get("lambda_per_decade", 0.0))
        sign = float(np.sign(lam))  # the drift goes the fit's way
        out["present"] = bool(
            out["z"] * sign >= Z_PRESENT or out["statistic"] * sign >= CORR_PRESENT
        )
        return out
