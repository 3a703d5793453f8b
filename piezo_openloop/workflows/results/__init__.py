"""The reproduction report ``docs/results.md`` (``make results``; no ROS import).

Identify-then-compensate on the simulated presets, on the papers' own scenarios:
the identification experiments of :mod:`piezo_openloop.workflows.experiments` (with sensor noise)
are fitted by :func:`piezo_openloop.identify.identify_model`, and the identified chain
runs offline (:func:`piezo_openloop.graph.simulate.simulate_run`) against the same plant
with another noise seed.  Plant structure (Bouc-Wen hysteresis + output quadratic +
Kelvin-Voigt creep bank + modal mechanics behind a band-limited amplifier) differs from
the compensator models (modified PI + 6-element linear creep / log creep controller +
second-order mode), so no figure is an inverse crime.  Metrics: docs/models.md s.6
(:mod:`piezo_openloop.core.metrics`).  Units: um and % in the report, SI inside.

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
