"""Where the installed configuration lives: ``share/piezo_openloop/config`` after a
colcon build (found through the ament index), else the source tree's ``config/``."""

from __future__ import annotations

from pathlib import Path

from piezo_openloop.params.files import ParamsError


def config_dir() -> Path:
    """The package's config/ folder."""
    source = Path(__file__).resolve().parents[2] / "config"
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("piezo_openloop")) / "config"
    except Exception:  # no ament index: an installed wheel without data files
        raise ParamsError("cannot find the piezo_openloop config/ folder") from None


def resolve_config(name_or_path: str | Path, kind: str = "") -> Path:
    """A file by path, or by name in config/<kind>/ (``NAME`` or ``NAME.yaml``)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    folder = config_dir() / kind if kind else config_dir()
    for candidate in (folder / f"{p.name}.yaml", folder / p.name):
        if candidate.is_file():
            return candidate
    known = sorted(f.stem for f in folder.glob("*.yaml"))
    what = f"{kind.rstrip('s')} " if kind else ""
    raise ParamsError(f"no {what}'{name_or_path}': not a file, and not one of {known}")
