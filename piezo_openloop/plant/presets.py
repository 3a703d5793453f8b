"""Plant presets (``config/plants/*.yaml``) and :func:`load_plant`."""

from __future__ import annotations

from pathlib import Path

from piezo_openloop.params.files import load_params
from piezo_openloop.params.resources import PACKAGE_URI, config_dir, resolve_file
from piezo_openloop.plant.plant import Plant


def preset_dir() -> Path:
    """``config/plants`` of the source tree or of the installed share directory."""
    return config_dir() / "plants"


def preset_names() -> list[str]:
    """Names of the presets shipped in ``config/plants`` (file stems)."""
    return sorted(p.stem for p in preset_dir().glob("*.yaml"))


def preset_path(preset_or_path: str | Path) -> Path:
    """Path of a preset name (``"bimorph"``), a params file path or a ``package://``
    URI (:func:`piezo_openloop.params.resources.resolve_file`)."""
    p = Path(preset_or_path)
    if str(preset_or_path).startswith(PACKAGE_URI):
        return resolve_file(preset_or_path, what="plant params file")
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ValueError(f"plant params file '{p}' does not exist")
        return p
    candidate = preset_dir() / f"{preset_or_path}.yaml"
    if not candidate.is_file():
        raise ValueError(
            f"unknown plant preset '{preset_or_path}' (known: {', '.join(preset_names())})"
        )
    return candidate


def load_plant(
    preset_or_path: str | Path,
    seed: int | None = None,
    sample_rate_hz: float | None = None,
    node_name: str | None = None,
) -> Plant:
    """Build a :class:`Plant` from a preset name or a ROS 2 params file.

    ``sample_rate_hz`` (Hz) overrides the file's ``sample_rate_hz``; ``seed`` seeds the
    sensor noise; ``node_name`` selects the params-file sections as rcl would.
    """
    params = load_params(preset_path(preset_or_path), node_name)
    return Plant.from_params(params, seed=seed, sample_rate_hz=sample_rate_hz)
