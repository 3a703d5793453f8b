"""Model-discrepancy workflow (core of ``piezo-openloop diagnose``, issue 7).

- :mod:`.predictor`: the model YAML's forward prediction of displacement from the drive
  voltage (static hysteresis model -> creep model -> second-order mode);
- :mod:`.residual`: residual statistics (windows, whiteness and independence tests,
  effective sample size, where and how the model and the measurement disagree);
- :mod:`.effects`: the catalogue of missing effects, one module per effect (its
  signature, a parametric augmentation fitted by least squares, a way to write it back
  into the model YAML, the stage that compensates it or what to do instead);
- :mod:`.workflow`: :func:`diagnose` (fit on part of the record, judge on the held-out
  part with an information criterion, repeat while a candidate earns its place), which
  orchestrates :mod:`.options`, :mod:`.augmented` (the chain, the criterion),
  :mod:`.search` (the candidates, the pair look-ahead, the model's own error) and
  :mod:`.gates` (evidence, the model's own error, practical significance);
- :mod:`.report`: the JSON report (docs/interfaces.md "Diagnose report") and the plots;
- :mod:`.cli`: ``register(parser)`` / ``handler(args)`` of the ``diagnose`` command.

No ROS import here.
"""

from __future__ import annotations

from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.workflow import DiagnoseOptions, Diagnosis, diagnose

__all__ = ["DiagnoseOptions", "Diagnosis", "ModelPredictor", "diagnose"]
