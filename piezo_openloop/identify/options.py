"""Options of the identification workflow (``piezo-openloop identify``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

THRESHOLD_METHODS = ("partition", "uniform")
HYSTERESIS_MODELS = (
    "pi",
    "modified_pi",
    "shaped_pi",
    "rate_dependent_pi",
    "rate_dependent_modified_pi",
    "bouc_wen",
    "generalized_pi",
    "auto",
)
RECORD_STARTS = ("auto", "first_sample", "rest")
CREEP_FORMS = ("linear", "log", "auto")
AUTO_ZV_REL_SIGMA = 0.01
SHAPER_TYPES = ("zv", "zvd", "zvdd", "ei", "auto", "predicted")


@dataclass(frozen=True)
class IdentifyOptions:
    """What to fit and how.

    n_operators: PI operator count; None selects it like the bimorph paper (Fig. 6): the
        smallest n in 1..max_operators whose mean absolute error is within
        ``operator_rel_tol`` of the best error at any larger n.
    max_operators: upper end of that search (the bimorph paper stops improving at 7).
    threshold_method: "partition" (bimorph paper, slope partition of the initial
        loading curve) or "uniform" (equal steps up to the largest voltage excursion).
    hysteresis_model: "pi" (plain PI), "modified_pi" (Kuhnen's dead-zone output map,
        asymmetric loops) or "shaped_pi" (every operator through its own nondecreasing
        piecewise-linear shape: rising and falling branches shaped independently,
        :class:`~piezo_openloop.core.hysteresis.ShapedPrandtlIshlinskii`),
        "rate_dependent_pi" (a PI in series with a unit-gain lag, fitted jointly),
        "rate_dependent_modified_pi" (the same lag behind a modified PI with
        ``n_dead_zones`` one-sided dead zones: :mod:`piezo_openloop.identify.rate_modified_fit`),
        "bouc_wen" (a Duhem-class model without return-point memory:
        :class:`~piezo_openloop.core.hysteresis.bouc_wen.BoucWenHysteresis`),
        "generalized_pi" (plays with their own rising and falling envelopes, fitted by
        the joint path whatever the records: :mod:`piezo_openloop.identify.generalized_fit`) or
        "auto" (class and size chosen on held-out data:
        :mod:`piezo_openloop.identify.selection`; with creep or dynamics runs beside the
        hysteresis runs, the whole forward model is identified as one instead:
        :mod:`piezo_openloop.identify.joint_workflow`, docs/models.md s.1).  With "auto"
        or a rate-dependent class the size (and lag) is chosen on held-out data, not by the
        Fig. 6 rule.
    holdout_fraction: share of every hysteresis record (its last samples) held out for
        that selection.
    selection_tol_pct: the selection takes the smallest candidate whose held-out fit is
        within this many percentage points of the best.
    max_delay_samples: largest dead time (samples) of the rate-dependent lag tried.
    record_start: state of the actuator before each hysteresis record: "first_sample"
        (demagnetised at the first voltage sample), "rest" (at rest at
        ``rest_voltage_v``, e.g. a record that starts with a jump from 0 V) or "auto"
        (the better in-sample fit of the two; the same when x[0] = rest_voltage_v).
    rest_voltage_v: the rest voltage (V) of record_start "rest".
    n_dead_zones: dead zones per side of the modified PI.
    shape_knots: knots per operator shape function of the shaped PI (>= 2).
    creep_form: "linear" (cantilever paper: Kelvin-Voigt elements, compensated without
        inversion) or "log" (bimorph paper: d0 (1 + lam log10(t/t0)), streamed as a
        Kelvin-Voigt bank).
        "auto": both fitted on the first ``1 - holdout_fraction`` of the hold, the one
        with the better fit on the held-out rest of the hold is kept (table in the
        report).
    creep_elements: first-order elements of the linear creep model.
    creep_skip_s: seconds after the step left out of the creep fit (the fast transient;
        t0 = 0.05 s of the bimorph paper).
    min_hold_s: shortest step hold accepted for creep (s).
    dynamics_window_s: seconds after the step used for the second-order fit.
    shaper: input shaper design for the identified mode: zv, zvd, zvdd or ei; "auto"
        (the command line's default) takes zv, the shortest (half the delay of zvd), when
        the mode is known to ``AUTO_ZV_REL_SIGMA`` (relative 1-sigma of wn) and zeta to
        20 %, and zvd (robust to about +-20 % of wn) otherwise; "predicted" (joint
        identification; elsewhere as "auto") picks none, zv or zvd, with or without the
        second mode, by the error each predicts in front of the identified linear part
        (:mod:`piezo_openloop.identify.shaper_choice`).
    refine_passes: with both hysteresis and creep fitted, how many times to refit the
        hysteresis on the creep-compensated slow runs and then the creep again (0: the
        plain one-pass order of docs/models.md s.1).  The slow runs still contain creep,
        which a one-pass PI absorbs; one pass removes most of it.
    """

    n_operators: int | None = None
    max_operators: int = 12
    operator_rel_tol: float = 0.05
    threshold_method: str = "partition"
    hysteresis_model: str = "pi"
    n_dead_zones: int = 3
    shape_knots: int = 10
    holdout_fraction: float = 0.25
    selection_tol_pct: float = 0.1
    max_delay_samples: int = 4
    record_start: str = "auto"
    rest_voltage_v: float = 0.0
    creep_form: str = "linear"
    creep_elements: int = 3
    creep_skip_s: float = 0.05
    min_hold_s: float = 60.0
    dynamics_window_s: float = 0.5
    shaper: str = "zvd"
    refine_passes: int = 4

    def __post_init__(self) -> None:
        n = self.n_operators
        if n is not None and (isinstance(n, bool) or int(n) != n or n < 1):
            raise ValueError(f"n_operators: must be an integer >= 1 or None, got {n!r}")
        if int(self.max_operators) != self.max_operators or self.max_operators < 1:
            raise ValueError(f"max_operators: must be an integer >= 1, got {self.max_operators!r}")
        if not self.operator_rel_tol >= 0:
            raise ValueError(f"operator_rel_tol: must be >= 0, got {self.operator_rel_tol!r}")
        if self.threshold_method not in THRESHOLD_METHODS:
            raise ValueError(
                f"threshold_method: must be one of {THRESHOLD_METHODS}, "
                f"got {self.threshold_method!r}"
            )
        if self.hysteresis_model not in HYSTERESIS_MODELS:
            raise ValueError(
                f"hysteresis_model: must be one of {HYSTERESIS_MODELS}, "
                f"got {self.hysteresis_model!r}"
            )
        k = self.shape_knots
        if isinstance(k, bool) or int(k) != k or k < 2:
            raise ValueError(f"shape_knots: must be an integer >= 2, got {k!r}")
        if int(self.n_dead_zones) != self.n_dead_zones or self.n_dead_zones < 0:
            raise ValueError(f"n_dead_zones: must be an integer >= 0, got {self.n_dead_zones!r}")
        if not 0.0 < self.holdout_fraction < 1.0:
            raise ValueError(f"holdout_fraction: must be in (0, 1), got {self.holdout_fraction!r}")
        if not self.selection_tol_pct >= 0:
            raise ValueError(
                f"selection_tol_pct: must be >= 0 (percentage points), "
                f"got {self.selection_tol_pct!r}"
            )
        d = self.max_delay_samples
        if isinstance(d, bool) or int(d) != d or d < 0:
            raise ValueError(f"max_delay_samples: must be an integer >= 0, got {d!r}")
        if self.record_start not in RECORD_STARTS:
            raise ValueError(
                f"record_start: must be one of {RECORD_STARTS}, got {self.record_start!r}"
            )
        if not math.isfinite(self.rest_voltage_v):
            raise ValueError(f"rest_voltage_v: must be finite (V), got {self.rest_voltage_v!r}")
        if self.creep_form not in CREEP_FORMS:
            raise ValueError(f"creep_form: must be one of {CREEP_FORMS}, got {self.creep_form!r}")
        if int(self.creep_elements) != self.creep_elements or self.creep_elements < 1:
            raise ValueError(
                f"creep_elements: must be an integer >= 1, got {self.creep_elements!r}"
            )
        if not self.creep_skip_s >= 0:
            raise ValueError(f"creep_skip_s: must be >= 0 (s), got {self.creep_skip_s!r}")
        if not self.min_hold_s > 0:
            raise ValueError(f"min_hold_s: must be > 0 (s), got {self.min_hold_s!r}")
        if not self.dynamics_window_s > 0:
            raise ValueError(f"dynamics_window_s: must be > 0 (s), got {self.dynamics_window_s!r}")
        if self.shaper not in SHAPER_TYPES:
            raise ValueError(f"shaper: must be one of {SHAPER_TYPES}, got {self.shaper!r}")

        if int(self.refine_passes) != self.refine_passes or self.refine_passes < 0:
            raise ValueError(f"refine_passes: must be an integer >= 0, got {self.refine_passes!r}")

    @classmethod
    def from_any(cls, options: IdentifyOptions | Mapping[str, Any] | None) -> IdentifyOptions:
        """Options from None (defaults), an IdentifyOptions or a mapping of field names."""
        if options is None:
            return cls()
        if isinstance(options, IdentifyOptions):
            return options
        if not isinstance(options, Mapping):
            raise ValueError(
                f"options: expected a mapping or IdentifyOptions, got {type(options).__name__}"
            )
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"options: unknown option(s) {unknown}; known: {sorted(known)}")
        return cls(**dict(options))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
