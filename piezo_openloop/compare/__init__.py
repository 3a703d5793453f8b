"""Offline comparison of runs against a baseline (``piezo-openloop compare``).

- :mod:`.scenario`: what kind of run this is (step, periodic, sweep, hold), its steps
  and reversals, which compensator stages ran.
- :mod:`.figures`: the docs/models.md s.6 figures of one run (through ``core.metrics`` only).
- :mod:`.compared`: one run of the comparison (:class:`ComparedRun`).
- :mod:`.report`: terminal table, JSON document (re-exports the plots' names).
- :mod:`.plots`: PNG plots.
- :mod:`.cli`: ``register(parser)`` and ``handler(args) -> int`` for the CLI.

Plain numpy / matplotlib (Agg); no ROS import.
"""

from .figures import FigureOptions, RunFigures, differences, run_figures
from .report import ComparedRun, comparison_document, comparison_table, write_plots
from .scenario import KINDS, Scenario, chain_description, detect_scenario, kind_from_shape

__all__ = [
    "KINDS",
    "ComparedRun",
    "FigureOptions",
    "RunFigures",
    "Scenario",
    "chain_description",
    "comparison_document",
    "comparison_table",
    "detect_scenario",
    "differences",
    "kind_from_shape",
    "run_figures",
    "write_plots",
]
