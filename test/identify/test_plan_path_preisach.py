"""The whole path (plan -> record -> identify --plan -> feedforward of an unseen
triangle) on Preisach actuators: a structure with return-point memory, unlike both the
project's Bouc-Wen plant and the Duhem actuator of test_plan_path.py
(:class:`piezo_openloop.workflows.studies.foreign_plants.ForeignPlant`, relays on a
14-level grid over 0..100 V, a reversible part, log or fractional creep, a sensor lag
and noise).  The class is chosen on held-out data; measured on seeds 1..3 (the plants
the family draws since it has three kinds): worst error 3.0 / 2.4 / 5.5 um against a
baseline of 6.3 / 5.7 / 9.9 um (7 / 7 / 12 % of the triangle's stroke: the 14-level
relay grid makes loops of steps that no few-operator PI follows).  Asserted: the
compensated worst error is at least a quarter below the baseline's.  Since issue 23 the
class is chosen on held-out records by the largest error, the criterion compensation
inherits; on seeds 1 and 3 that is bouc_wen, although a Preisach loop has return-point
memory and bouc_wen has not (the held-out records do not exercise it)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from test_plan_path import FS, LAB, _read_csv

from piezo_openloop.cli.main import main
from piezo_openloop.identify import read_model
from piezo_openloop.workflows.studies.foreign_plants import ForeignPlant

# the Preisach relays live on 0..100 V: the lab's driver range
LAB_0_100 = LAB.replace("v_min: -20.0", "v_min: 0.0").replace("v_max: 120.0", "v_max: 100.0")


def _preisach_plant(seed: int) -> ForeignPlant:
    rng = np.random.default_rng(seed)
    while True:
        plant = ForeignPlant.random(rng)
        if plant.kind == "preisach":
            plant.effect = {"name": "creep", "lambda": 0.05}
            return plant


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_plan_identify_feedforward_on_a_preisach_actuator(seed, tmp_path, capsys):
    plant = _preisach_plant(seed)
    noise = np.random.default_rng(seed + 100)

    def displacement(v, noisy=True):
        v = np.asarray(v, dtype=float)
        y = plant.noise_free(np.arange(v.size) / FS, v, np.zeros(v.size))
        return y + (plant.noise_m * noise.standard_normal(v.size) if noisy else 0.0)

    config = tmp_path / "lab.yaml"
    config.write_text(LAB_0_100, encoding="utf-8")
    assert main(["plan", "--config", str(config), "--out", str(tmp_path / "plan")]) == 0
    manifest = yaml.safe_load((tmp_path / "plan" / "manifest.yaml").read_text(encoding="utf-8"))
    args = ["identify", "--plan", str(tmp_path / "plan" / "manifest.yaml")]
    args += ["--out", str(tmp_path / "model.yaml"), "--parts", "hysteresis,creep"]
    for entry in manifest["runs"]:
        d = _read_csv(tmp_path / "plan" / entry["file"])
        path = tmp_path / f"{entry['name']}_recorded.csv"
        table = np.column_stack([d["time"], d["voltage"], displacement(d["voltage"])])
        np.savetxt(path, table, delimiter=",", header="time,voltage,displacement", comments="")
        args += ["--data", str(path)]
    assert main(args) == 0
    model = read_model(tmp_path / "model.yaml")

    t = np.arange(0, 30.0, 1 / FS)
    g = plant.gain_m  # unseen amplitude and period: 20..60 % of the full-range stroke
    ref = 0.2 * g + 0.4 * g * (1 - np.abs(2 * ((t / 7.5) % 1.0) - 1))
    ref_csv, drive_csv = tmp_path / "ref.csv", tmp_path / "drive.csv"
    table = np.column_stack([t, ref])
    np.savetxt(ref_csv, table, delimiter=",", header="time,reference", comments="")
    ff = ["feedforward", "--model", str(tmp_path / "model.yaml"), "--reference", str(ref_csv)]
    ff += ["--out", str(drive_csv), "--config", str(config)]
    assert main([*ff, "--stages", "creep_compensator,hysteresis_inverse"]) == 0
    v = _read_csv(drive_csv)["voltage"]
    tail = t >= 7.5  # after the first period
    err_c = displacement(v, noisy=False)[tail] - ref[tail]
    err_b = displacement(ref / model.params["static_gain_m_per_v"], noisy=False)[tail] - ref[tail]
    worst_c = np.max(np.abs(err_c - np.mean(err_c)))
    worst_b = np.max(np.abs(err_b - np.mean(err_b)))
    assert worst_c < 0.75 * worst_b, (seed, worst_c, worst_b)
    # the class is chosen on held-out records by the largest error (issue 23), not by
    # the structure we know the plant has: any class of the chain may win
    assert model.params["hysteresis"]["type"] in {"pi", "shaped_pi", "bouc_wen",
                                                  "rate_dependent_pi"}  # fmt: skip
