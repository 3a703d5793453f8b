"""Measured data (``<repo>/../shared/data/yan9a``, yan9a/DiscreteBacklashOperator, MIT):
identify the hysteresis on ``model.csv`` with the command line, predict ``test.csv``
(a different drive with minor loops, never used for fitting) and require fit >= 97.5 %
(issue 23), the sensor offset (a tare) the only value taken from ``test.csv``.

The sensor offset of each file is unknown (mean removed per file, see the data's
README), so the prediction estimates it (:func:`piezo_openloop.identify.predict.predict_run`).
The data folder is the ``yan9a_dir`` fixture (test/conftest.py): skipped when the data is
missing, failed when it is missing in CI (``CI=true``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.identify import read_model
from piezo_openloop.identify.predict import predict_run
from piezo_openloop.io import load_run


@pytest.fixture(scope="module")
def identified(yan9a_dir: Path, tmp_path_factory):
    out = tmp_path_factory.mktemp("yan9a") / "model.yaml"
    rc = main(
        [
            "identify",
            "--data",
            f"hysteresis={yan9a_dir / 'model.csv'}",
            "--parts",
            "hysteresis",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    return read_model(out)


def test_identify_on_model_predicts_test_above_97_5_percent(identified, yan9a_dir):
    h = identified.params["hysteresis"]
    # the displacement lags every voltage reversal: the data shows rate dependence; the
    # rising and falling branches curve differently: a modified PI behind the lag
    # (chosen on model.csv's held-out tail, docs/models.md s.2)
    assert h["type"] == "rate_dependent_pi" and h["pi"]["type"] == "modified_pi"
    pred = predict_run(h, load_run(yan9a_dir / "test.csv"))
    assert pred.fit_pct >= 97.5, f"test.csv fit {pred.fit_pct:.2f} %"
    # the model predicts displacement from rest (H(0 V) = 0: the records start at 1.8 V,
    # docs/models.md s.1 "Reference frame"); model.csv's sensor offset is in the file
    assert identified.details["sensor"]["offset_m"] < -20e-6
    # test.csv's offset differs from model.csv's by a few um (each file mean-removed)
    assert abs(pred.sensor_offset_m - identified.details["sensor"]["offset_m"]) < 5e-6


def test_static_pi_of_the_plain_reference_stays_below(identified, yan9a_dir):
    """The reference point of the data's README (a static PI, here forced): the rate-
    dependent model must beat it on the held-out file."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pi.yaml"
        args = ["identify", "--data", f"hysteresis={yan9a_dir / 'model.csv'}", "--parts"]
        args += ["hysteresis", "--out", str(path), "--option", "hysteresis_model=pi"]
        assert main(args) == 0
        static = predict_run(
            read_model(path).params["hysteresis"], load_run(yan9a_dir / "test.csv")
        )
    rate = predict_run(identified.params["hysteresis"], load_run(yan9a_dir / "test.csv"))
    print(f"test.csv fit: rate-dependent {rate.fit_pct:.2f} %, static PI {static.fit_pct:.2f} %")
    assert rate.fit_pct > static.fit_pct + 1.0
