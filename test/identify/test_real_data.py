"""Measured data (``<repo>/../shared/data/yan9a``, yan9a/DiscreteBacklashOperator, MIT):
identify the hysteresis on ``model.csv`` with the command line, predict ``test.csv``
(a different drive with minor loops, never used for fitting) and require fit >= 97 %.

The sensor offset of each file is unknown (mean removed per file, see the data's
README), so the prediction estimates it (:func:`piezo_openloop.identify.predict.predict_run`).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.identify import read_model
from piezo_openloop.identify.predict import predict_run
from piezo_openloop.io import load_run

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("PIEZO_OPENLOOP_SHARED_DATA", REPO.parent / "shared" / "data"))
YAN9A = DATA / "yan9a"

pytestmark = pytest.mark.skipif(
    not (YAN9A / "model.csv").is_file(),
    reason=f"measured data not found at {YAN9A} (CI places shared/data beside the clone)",
)


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("yan9a") / "model.yaml"
    rc = main(
        [
            "identify",
            "--data",
            f"hysteresis={YAN9A / 'model.csv'}",
            "--parts",
            "hysteresis",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    return read_model(out)


def test_identify_on_model_predicts_test_above_97_percent(identified):
    h = identified.params["hysteresis"]
    # the displacement lags every voltage reversal: the data shows rate dependence
    assert h["type"] == "rate_dependent_pi"
    pred = predict_run(h, load_run(YAN9A / "test.csv"))
    assert pred.fit_pct >= 97.0, f"test.csv fit {pred.fit_pct:.2f} %"
    assert abs(pred.sensor_offset_m) < 5e-6  # a few um of sensor zero, not a misfit


def test_static_pi_of_the_plain_reference_stays_below(identified):
    """The reference point of the data's README (a static PI, here forced): the rate-
    dependent model must beat it on the held-out file."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pi.yaml"
        args = ["identify", "--data", f"hysteresis={YAN9A / 'model.csv'}", "--parts"]
        args += ["hysteresis", "--out", str(path), "--option", "hysteresis_model=pi"]
        assert main(args) == 0
        static = predict_run(read_model(path).params["hysteresis"], load_run(YAN9A / "test.csv"))
    rate = predict_run(identified.params["hysteresis"], load_run(YAN9A / "test.csv"))
    assert rate.fit_pct > static.fit_pct + 1.0
