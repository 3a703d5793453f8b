"""How samples stream, chosen from the sample rate (no ROS import): the default samples
per message B and lockstep window, and the generator's lag bound against what the chain
can buffer (README "Samples per message", docs/interfaces.md "Node parameters")."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from piezo_openloop.errors import ParamsError
from piezo_openloop.signals import HISTORY_DEPTH

#: the default message period (s): ``samples_per_message: 0`` is round(fs * this), at
#: least 1 (README "Samples per message")
MESSAGE_PERIOD_S = 0.01
#: ``window: 0`` (lockstep samples in flight) is this many messages, at least 50 samples
WINDOW_MESSAGES = 10


def auto_samples_per_message(sample_rate_hz: float) -> int:
    """B for ``samples_per_message: 0``: :data:`MESSAGE_PERIOD_S` of samples, at least 1."""
    return max(1, round(float(sample_rate_hz) * MESSAGE_PERIOD_S))


def resolve_auto(p: dict[str, Any]) -> dict[str, Any]:
    """``samples_per_message: 0`` and ``window: 0`` replaced, in place, by what they
    mean at the node's sample rate (returns ``p``)."""
    if p.get("samples_per_message") == 0 and "sample_rate_hz" in p:
        p["samples_per_message"] = auto_samples_per_message(p["sample_rate_hz"])
    if p.get("window") == 0:
        p["window"] = max(50, WINDOW_MESSAGES * int(p.get("samples_per_message") or 1))
    return p


def check_generator(p: Mapping[str, Any]) -> None:
    """reference_generator: ``max_lag_s`` below what the chain can buffer (the history of
    every sample topic, HISTORY_DEPTH messages of samples_per_message samples), so a run
    that falls behind stops before a sample is overwritten."""
    buffered_s = HISTORY_DEPTH * p["samples_per_message"] / p["sample_rate_hz"]
    if p["pacing"] == "realtime" and not p["max_lag_s"] < buffered_s:
        raise ParamsError(
            f"parameter 'max_lag_s': {p['max_lag_s']:g} s is not below what the chain "
            f"buffers ({HISTORY_DEPTH} messages of {p['samples_per_message']} samples at "
            f"{p['sample_rate_hz']:g} Hz = {buffered_s:g} s)"
        )
