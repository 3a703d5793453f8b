"""Model files: an identified model as a ROS 2 params file (section ``/**``).

The file holds exactly the model keys (``hysteresis``, ``creep``, ``shaper``,
``static_gain_m_per_v``, ``linear``: :mod:`piezo_openloop.identify.linear_params`) under
``/**: ros__parameters:``, so a stage node reads it as its ``model_file`` (or its
``--params-file``) and :func:`piezo_openloop.params.files.load_params` reads it offline.
The fit % figures are kept in ``# fit_percent.<part>: value`` comment lines at the top
(ROS ignores comments; :func:`read_model` reads them back), and the identification
records' sensor offset (m, their mean: docs/models.md s.1 "Reference frame"; a report of
the sensor, no stage reads it) in ``# sensor_offset_m: value``, read back into
``details["sensor"]["offset_m"]``.
"""

from __future__ import annotations

import re
from pathlib import Path

from piezo_openloop.core.checks import first_nonfinite
from piezo_openloop.identify.checks import PARTS
from piezo_openloop.identify.workflow import IdentifiedModel
from piezo_openloop.params.files import ParamsError, dump_params, load_params

MODEL_KEYS = ("hysteresis", "creep", "shaper", "static_gain_m_per_v", "linear")
_FIT_LINE = re.compile(r"^#\s*fit_percent\.(\w+):\s*([-+0-9.eEinfa]+)\s*$")
_OFFSET_LINE = re.compile(r"^#\s*sensor_offset_m:\s*([-+0-9.eE]+)\s*$")


def sensor_offset(model: IdentifiedModel) -> float | None:
    """The identification records' sensor offset (m): the mean of the
    ``sensor_offsets_m`` the hysteresis part reports, None without them."""
    offsets = model.details.get("hysteresis", {}).get("sensor_offsets_m")
    if not offsets:
        sensor = model.details.get("sensor", {})
        return float(sensor["offset_m"]) if "offset_m" in sensor else None
    return float(sum(offsets.values()) / len(offsets))


def write_model(model: IdentifiedModel, path: str | Path) -> None:
    """Write ``model.params`` to ``path`` as a ROS 2 params file (section ``/**``).

    Raises ``ParamsError`` (a ValueError naming the file and parameter) if a value is
    not a valid ROS 2 parameter.
    """
    if not isinstance(model, IdentifiedModel):
        raise ValueError(f"model: expected an IdentifiedModel, got {type(model).__name__}")
    path = Path(path)
    params = {k: model.params[k] for k in MODEL_KEYS if k in model.params}
    dump_params(params, path)
    header = ["# piezo_openloop model written by `piezo-openloop identify` (SI units)"]
    header += [f"# fit_percent.{p}: {model.fits[p]!r}" for p in PARTS if p in model.fits]
    offset = sensor_offset(model)
    if offset is not None:
        header.append(f"# sensor_offset_m: {offset!r}")
    path.write_text("\n".join(header) + "\n" + path.read_text(encoding="utf-8"), encoding="utf-8")


def read_model(path: str | Path) -> IdentifiedModel:
    """Read a model file written by :func:`write_model` (or by hand).

    Raises ``ParamsError`` naming the file when it is not a params file or holds none
    of the model keys.
    """
    path = Path(path)
    params = load_params(path)
    found = {k: params[k] for k in MODEL_KEYS if k in params}
    if not found:
        raise ParamsError(f"{path}: no model parameters (expected some of {list(MODEL_KEYS)})")
    bad = first_nonfinite(found)
    if bad is not None:
        raise ParamsError(f"{path}: parameter '{bad[0]}' is not finite ({bad[1]})")
    fits: dict[str, float] = {}
    details: dict[str, dict] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        o = _OFFSET_LINE.match(line.strip())
        if o:
            try:
                details["sensor"] = {"offset_m": float(o.group(1))}
            except ValueError:
                pass
            continue
        m = _FIT_LINE.match(line.strip())
        if m and m.group(1) in PARTS:
            try:
                fits[m.group(1)] = float(m.group(2))
            except ValueError:
                continue
    return IdentifiedModel(params=found, fits=fits, details=details)
