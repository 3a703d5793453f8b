"""The compensation chain built from validated node parameters (no ROS import).

The nodes and the offline simulator call the same factories here, so a topic-level run
and an offline run of the same configuration use identical block objects and agree
sample for sample.  Each factory takes the flat, validated parameters of one node
(:func:`piezo_openloop.registry.validate`) and returns a fresh block for one channel.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from piezo_openloop.core.block import Gain, Identity, StreamingBlock
from piezo_openloop.core.checks import first_nonfinite
from piezo_openloop.params.files import ParamsError, deep_merge, load_params
from piezo_openloop.params.resources import resolve_file
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import validate


def channel_entry(p: Mapping[str, Any], name: str, channel: int) -> str:
    """Channel ``channel``'s entry of the per-channel list ``name`` (``channel_model_files``,
    ``channel_presets``): [""] (the default) or "" means none; otherwise the list has
    one entry per ``channels`` name (a ParamsError naming both otherwise)."""
    entries = list(p.get(name, [""]))
    channels = list(p.get("channels", ["tip"]))
    if entries == [""]:
        return ""
    if len(entries) != len(channels):
        raise ParamsError(
            f"parameter '{name}': {len(entries)} entries {entries} for the "
            f"{len(channels)} channels {channels}"
        )
    return str(entries[channel])


def model_subtree(p: Mapping[str, Any], prefix: str, channel: int = 0) -> dict[str, Any]:
    """A model's parameters: inline ``prefix.*`` over those in the channel's model file
    (``channel_model_files[channel]``, else ``model_file``, if set: a ``package://`` URI,
    an absolute path, or a path relative to the working directory)."""
    inline = subtree(p, prefix)
    _refuse_nonfinite(inline, f"parameter '{prefix}.", "")
    path = channel_entry(p, "channel_model_files", channel) or p.get("model_file", "")
    if not path:
        return inline
    model = load_params(resolve_file(path, what="parameter 'model_file'"))
    _refuse_nonfinite(model, "parameter '", f"{path}: ")  # any number of the model file
    from_file = model.get(prefix, {})
    if not isinstance(from_file, Mapping):
        raise ParamsError(f"{path}: '{prefix}' is not a mapping")
    return {**from_file, **inline}


def _refuse_nonfinite(tree: Mapping[str, Any], name_prefix: str, where: str) -> None:
    """ParamsError naming the first NaN or infinite number of a model's parameters."""
    found = first_nonfinite(dict(tree))
    if found is not None:
        raise ParamsError(f"{where}{name_prefix}{found[0]}' is not finite ({found[1]})")


def _model_error(node: str, prefix: str, exc: Exception) -> ParamsError:
    return ParamsError(f"{node}: bad '{prefix}' model parameters: {exc}")


def build_input_shaper(p: Mapping[str, Any], channel: int = 0) -> StreamingBlock:
    """m -> m.  ``shaper.*``: see :func:`piezo_openloop.core.shaping.shaper_from_params`."""
    if not p["enabled"]:
        return Identity()
    from piezo_openloop.core.shaping import streaming_shaper

    tree = model_subtree(p, "shaper", channel)
    try:
        return streaming_shaper(tree, 1.0 / p["sample_rate_hz"])
    except (KeyError, ValueError, TypeError) as exc:
        raise _model_error("input_shaper", "shaper", exc) from None


def build_creep_compensator(p: Mapping[str, Any], channel: int = 0) -> StreamingBlock:
    """m -> m.  ``creep.*``: see :func:`piezo_openloop.core.creep.creep_compensator_from_params`."""
    if not p["enabled"]:
        return Identity()
    from piezo_openloop.core.creep import at_sample_period, creep_compensator_from_params

    tree = model_subtree(p, "creep", channel)
    try:
        # a model identified at another rate is re-discretised for this run's rate
        return creep_compensator_from_params(at_sample_period(tree, 1.0 / p["sample_rate_hz"]))
    except (KeyError, ValueError, TypeError) as exc:
        raise _model_error("creep_compensator", "creep", exc) from None


def build_hysteresis_inverse(p: Mapping[str, Any], channel: int = 0) -> StreamingBlock:
    """m -> V.  Bypassed: the plain open-loop gain V = y / static_gain_m_per_v."""
    if not p["enabled"]:
        return Gain(1.0 / p["static_gain_m_per_v"])
    from piezo_openloop.core.hysteresis import HysteresisCompensator

    tree = model_subtree(p, "hysteresis", channel)
    try:
        return HysteresisCompensator.from_params(tree)
    except (KeyError, ValueError, TypeError) as exc:
        raise _model_error("hysteresis_inverse", "hysteresis", exc) from None


def build_driver(p: Mapping[str, Any]):
    """V -> V: the safety limits of :class:`piezo_openloop.core.driver.SafeDriver`."""
    from piezo_openloop.core.driver import DriverLimits, SafeDriver

    try:
        limits = DriverLimits(
            v_min=p["limits.v_min"],
            v_max=p["limits.v_max"],
            slew_rate_v_per_s=p["limits.slew_rate_v_per_s"],
            max_frequency_hz=p["limits.max_frequency_hz"] or None,
            max_amplitude_v=p["limits.max_amplitude_v"] or None,
            safe_voltage=p["limits.safe_voltage"],
            watchdog_timeout_s=p["watchdog_timeout_s"] or 1e9,
            soft_start_s=p["soft_start_s"] or None,
        )
    except ValueError as exc:
        raise ParamsError(f"actuator_driver: limits: {exc}") from None
    return SafeDriver(limits, 1.0 / p["sample_rate_hz"])


def build_plant(p: Mapping[str, Any], channel: int = 0):
    """V -> m: the simulated actuator of preset ``channel_presets[channel]`` (else
    ``preset``; a name or path), seeded per channel; ``plant.*`` parameters given to the
    node override the preset's."""
    from piezo_openloop.plant import Plant
    from piezo_openloop.plant.presets import preset_path

    try:
        preset = channel_entry(p, "channel_presets", channel) or p["preset"]
        params = load_params(preset_path(preset))
    except ValueError as exc:
        raise ParamsError(f"parameter 'preset': {exc}") from None
    overrides = subtree(p, "plant")
    if overrides:
        params = deep_merge(params, {"plant": overrides})
    try:
        return Plant.from_params(
            params, seed=p["seed"] + channel, sample_rate_hz=p["sample_rate_hz"]
        )
    except (KeyError, ValueError, TypeError) as exc:
        raise ParamsError(f"plant_simulator: bad plant parameters: {exc}") from None


BUILDERS = {
    "input_shaper": build_input_shaper,
    "creep_compensator": build_creep_compensator,
    "hysteresis_inverse": build_hysteresis_inverse,
}


def node_params(config: str | Path | Mapping[str, Any], node: str) -> dict[str, Any]:
    """Validated flat parameters of ``node`` from a params file (or a nested mapping)."""
    raw = load_params(config, node) if isinstance(config, (str, Path)) else config
    return validate(node, raw)
