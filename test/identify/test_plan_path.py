"""The whole path on a foreign actuator (:mod:`foreign_plant`): plan -> record the
planned drives -> identify --plan -> feedforward of an unseen trajectory.

Scored as the report scores a triangle: the worst |y - y_r| in % of the stroke after
the first period, with only the actuator's known constant sensor offset removed (no
mean error removed).  The +-1 % target is not met on this foreign actuator (about 8.1 %
measured, baseline about 46 %); the bars checked are the ones README states: at most
PLAN_BAR_PCT, and below a quarter of the baseline's.  ``pytest -s`` prints the figures."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from foreign_plant import OFFSET_M, foreign_displacement

from piezo_openloop.cli.main import main
from piezo_openloop.identify import read_model

FS = 200.0
#: the worst error (% of stroke) the test allows on this foreign actuator (README)
PLAN_BAR_PCT = 12.0
LAB = (
    "/**:\n  ros__parameters:\n    sample_rate_hz: 200.0\n"
    "/piezo/actuator_driver:\n  ros__parameters:\n    limits:\n      v_min: -20.0\n"
    "      v_max: 120.0\n"
)


def _read_csv(path) -> dict[str, np.ndarray]:
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    names = [n.strip() for n in lines[0].split(",")]
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    config = root / "lab.yaml"
    config.write_text(LAB, encoding="utf-8")
    assert main(["plan", "--config", str(config), "--out", str(root / "plan")]) == 0
    manifest = yaml.safe_load((root / "plan" / "manifest.yaml").read_text(encoding="utf-8"))
    recorded = []
    for entry in manifest["runs"]:
        data = _read_csv(root / "plan" / entry["file"])
        t, v = data["time"], data["voltage"]
        y = foreign_displacement(v, FS)
        path = root / f"{entry['name']}_recorded.csv"
        np.savetxt(
            path,
            np.column_stack([t, v, y]),
            delimiter=",",
            header=f"sample_rate_hz: {FS:g}\ntime,voltage,displacement",
            comments="",
        )
        text = path.read_text(encoding="utf-8").replace("sample_rate_hz", "# sample_rate_hz", 1)
        path.write_text(text, encoding="utf-8")
        recorded.append(path)
    return root, config, manifest, recorded


def test_plan_covers_the_lab_range(lab):
    _, _, manifest, _ = lab
    parts = {r["part"] for r in manifest["runs"]}
    assert parts == {"hysteresis", "creep"}  # 200 Hz: no dynamics drive, and a note says so
    assert any("dynamics" in n for n in manifest["notes"])
    hyst = next(r for r in manifest["runs"] if r["part"] == "hysteresis")
    assert hyst["voltage_range_v"] == [-20.0, 120.0]


def test_identify_from_the_plan_then_feedforward_beats_the_baseline(lab, capsys):
    root, config, _, recorded = lab
    model_file = root / "model.yaml"
    args = ["identify", "--plan", str(root / "plan" / "manifest.yaml"), "--out", str(model_file)]
    args += ["--parts", "hysteresis,creep"]
    for path in recorded:
        args += ["--data", str(path)]
    assert main(args) == 0
    model = read_model(model_file)
    assert {"hysteresis", "creep"} <= set(model.params)
    t = np.arange(0, 30.0, 1 / FS)
    ref = 20e-6 + 40e-6 * (1 - np.abs(2 * ((t / 7.5) % 1.0) - 1))  # unseen amplitude, period
    ref_csv = root / "ref.csv"
    np.savetxt(
        ref_csv, np.column_stack([t, ref]), delimiter=",", header="time,reference", comments=""
    )
    drive_csv = root / "drive.csv"
    capsys.readouterr()
    assert (
        main(
            [
                "feedforward",
                "--model",
                str(model_file),
                "--reference",
                str(ref_csv),
                "--out",
                str(drive_csv),
                "--config",
                str(config),
                "--stages",
                "creep_compensator,hysteresis_inverse",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err  # within the limits (it starts at 20 um: warned, ramped to)
    assert "saturated" not in err and "more than the driver's limits" not in err, err
    assert "not at rest" in err
    v = _read_csv(drive_csv)["voltage"]
    k = model.params["static_gain_m_per_v"]
    tail = t >= 7.5
    err_c = foreign_displacement(v, FS)[tail] - ref[tail]
    err_b = foreign_displacement(ref / k, FS)[tail] - ref[tail]
    stroke = float(np.ptp(ref))
    worst_c = 100 * np.max(np.abs(err_c - OFFSET_M)) / stroke  # the known sensor offset
    worst_b = 100 * np.max(np.abs(err_b - OFFSET_M)) / stroke
    print(f"foreign actuator, plan path: worst {worst_c:.2f} % of stroke "
          f"(baseline {worst_b:.2f} %)")  # fmt: skip
    assert worst_c <= PLAN_BAR_PCT, (worst_c, worst_b)
    assert worst_c < 0.25 * worst_b, (worst_c, worst_b)
    # the class is chosen on held-out records by the largest error (issue 23), not by
    # the structure we know the actuator has (Duhem): a plain PI may win there
    assert model.params["hysteresis"]["type"] in {"pi", "shaped_pi", "bouc_wen",
                                                  "rate_dependent_pi"}  # fmt: skip
