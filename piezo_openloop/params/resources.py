"""Where the installed configuration lives, and how a file named in a params file is
found: ``share/piezo_openloop/config`` after a colcon build (found through the ament
index), else the source tree's ``config/``.

A file parameter (``model_file``, a plant ``preset`` path) is one of:

- ``package://<package>/<path>``: ``<path>`` in the package's share directory (the ROS
  convention; for this package also the source tree, so the same file works before and
  after ``colcon build``), e.g. ``package://piezo_openloop/config/models/bimorph.yaml``;
- an absolute path;
- a relative path: relative to the working directory, as ROS tools read it (the offline
  tools, which know the params file, resolve it against that file's folder first).
"""

from __future__ import annotations

from pathlib import Path

from piezo_openloop.errors import ParamsError

PACKAGE = "piezo_openloop"
PACKAGE_URI = "package://"


def _source_root() -> Path | None:
    """The source tree (the folder holding config/ and package.xml), if this is one."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "config").is_dir() and (root / "package.xml").is_file() else None


def share_dir(package: str = PACKAGE) -> Path:
    """A package's share directory through the ament index (this package: the source
    tree when running from it)."""
    if package == PACKAGE and (root := _source_root()) is not None:
        return root
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package))
    except Exception:  # no ament index, or the package is not installed
        raise ParamsError(
            f"cannot find the share directory of package '{package}' (is its install "
            "space sourced, i.e. on AMENT_PREFIX_PATH?)"
        ) from None


def config_dir() -> Path:
    """The package's config/ folder."""
    folder = share_dir() / "config"
    if not folder.is_dir():
        raise ParamsError(f"cannot find the {PACKAGE} config/ folder (looked in {folder})")
    return folder


def resolve_file(name: str | Path, base: Path | None = None, what: str = "file") -> Path:
    """The path of a file parameter: a ``package://`` URI, an absolute path, or a path
    relative to ``base`` (a params file's folder) or else to the working directory.
    Raises ParamsError naming the file when it does not exist."""
    text = str(name)
    if text.startswith(PACKAGE_URI):
        package, _, rel = text[len(PACKAGE_URI) :].partition("/")
        if not package or not rel:
            raise ParamsError(f"{what} '{text}': expected package://<package>/<path>")
        path = share_dir(package) / rel
    else:
        path = Path(text)
        if not path.is_absolute() and base is not None and (base / path).exists():
            path = base / path
    if not path.is_file():
        raise ParamsError(f"{what} '{text}': no such file ({path})")
    return path


def resolve_config(name_or_path: str | Path, kind: str = "") -> Path:
    """A file by path or ``package://`` URI, or by name in config/<kind>/ (``NAME`` or
    ``NAME.yaml``)."""
    text = str(name_or_path)
    if text.startswith(PACKAGE_URI):
        return resolve_file(text, what=f"{kind.rstrip('s') or 'config'} file")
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
