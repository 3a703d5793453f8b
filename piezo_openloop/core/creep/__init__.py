"""Creep: logarithmic model, streaming kernels, identification, compensators
(docs/models.md s.3)."""

from piezo_openloop.core.creep.compensators import (
    LinearCreepCompensator,
    LogCreepCompensator,
    at_sample_period,
    creep_compensator_from_params,
    creep_model_from_params,
    creep_model_output,
    fit_log_creep_compensator,
)
from piezo_openloop.core.creep.kelvin_voigt import (
    KelvinVoigtCreep,
    fit_bank_weights,
    identify_linear_creep,
    log_creep_kelvin_voigt_fit,
)
from piezo_openloop.core.creep.log_kernel import (
    LogCreepKernel,
    LogDecadesKernel,
    fit_shifted_log_weights,
    kernel_approximation_error,
    log_uniform_time_constants,
)
from piezo_openloop.core.creep.log_model import (
    fit_log_form,
    identify_log_creep,
    log_creep_response,
    log_creep_step,
    log_decades,
)

__all__ = [
    "KelvinVoigtCreep",
    "LinearCreepCompensator",
    "LogCreepCompensator",
    "LogCreepKernel",
    "LogDecadesKernel",
    "at_sample_period",
    "creep_compensator_from_params",
    "creep_model_from_params",
    "creep_model_output",
    "fit_bank_weights",
    "fit_log_creep_compensator",
    "fit_log_form",
    "fit_shifted_log_weights",
    "identify_linear_creep",
    "identify_log_creep",
    "kernel_approximation_error",
    "log_creep_kelvin_voigt_fit",
    "log_creep_response",
    "log_creep_step",
    "log_decades",
    "log_uniform_time_constants",
]
