"""The reproduction report ``docs/results.md`` (``make results``; no ROS import).

Identify-then-compensate on the simulated presets, on the papers' own scenarios:
the identification experiments of :mod:`piezo_openloop.workflows.experiments` (with sensor noise)
are fitted by :func:`piezo_openloop.identify.identify_model`, and the identified chain
runs offline (:func:`piezo_openloop.graph.simulate.simulate_run`) against the same plant
with another noise seed.  The plant (Bouc-Wen hysteresis + output quadratic +
Kelvin-Voigt creep bank + modal mechanics behind a band-limited amplifier) and the
compensator differ in structure where the report says *foreign structure* (the shaped
PI / plain PI of the preset sections, the out-of-sample column *shaped_pi*: the
headline figures); the shipped bimorph model's ``bouc_wen`` class is the plant's own
hysteresis structure, and its figures are labelled *own structure* (best case).  Every
section says whether it is scored in sample (the identification's experiments, another
noise seed) or out of sample.  Vibration is residual vibration after the shaper's span
(:func:`piezo_openloop.core.metrics.residual_vibration_amplitude`).  Metrics:
docs/models.md s.6 (:mod:`piezo_openloop.core.metrics`).  Units: um and % in the
report, SI inside.

The package: :mod:`.figures` computes the numbers, :mod:`.report` renders them into the
Markdown template, :mod:`.command` is the ``results`` subcommand (arguments, writing the
report).
"""

from piezo_openloop.workflows.results.command import generate, handler, register, thesis_section
from piezo_openloop.workflows.results.figures import (
    bimorph_results,
    branch_errors_pct,
    cantilever_results,
    hysteresis_percent,
)
from piezo_openloop.workflows.results.report import render_markdown

__all__ = [
    "bimorph_results",
    "branch_errors_pct",
    "cantilever_results",
    "generate",
    "handler",
    "hysteresis_percent",
    "register",
    "render_markdown",
    "thesis_section",
]
