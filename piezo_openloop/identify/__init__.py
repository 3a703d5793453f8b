"""Offline identification of the compensator models (core of ``piezo-openloop identify``).

- :func:`identify_model` fits hysteresis, creep and dynamics models from measured runs
  in chain order (docs/models.md s.1) and returns an :class:`IdentifiedModel`;
- :func:`write_model` / :func:`read_model` store it as a ROS 2 params file;
- :class:`IdentificationError` (a ValueError) names the run and what is missing.

No ROS import here.
"""

from __future__ import annotations

from piezo_openloop.identify.checks import (
    PARTS,
    IdentificationError,
    StepInfo,
    classify_run,
    count_reversals,
    find_step,
)
from piezo_openloop.identify.model_io import read_model, write_model
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.workflow import IdentifiedModel, identify_model

__all__ = [
    "PARTS",
    "IdentificationError",
    "IdentifiedModel",
    "IdentifyOptions",
    "StepInfo",
    "classify_run",
    "count_reversals",
    "find_step",
    "identify_model",
    "read_model",
    "write_model",
]
