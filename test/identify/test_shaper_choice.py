"""shaper: auto by the error it predicts (issue 23, docs/models.md s.1 "Shaper by
predicted error")."""

from __future__ import annotations

import numpy as np

from piezo_openloop.identify.linear_fit import LinearDynamics
from piezo_openloop.identify.shaper_choice import choose_shaper, predicted_errors

FS = 5000.0
TS = 1.0 / FS


def _triangles(amp: float = 50e-6) -> list[np.ndarray]:
    t = np.arange(int(2 * FS)) / FS
    return [amp * (1 - np.abs(2 * ((t * f) % 1) - 1)) for f in (1.0, 4.0, 10.0)]


def test_a_lightly_damped_mode_is_shaped_and_a_well_damped_one_is_not():
    refs = _triangles()
    ringing = LinearDynamics(TS, 0, 0.0, ((2 * np.pi * 150.0, 0.01),), (1.0,), {"rel_wn": 0.002})
    sh, rows = choose_shaper(ringing, {"wn": 2 * np.pi * 150.0, "zeta": 0.01}, {}, refs)
    assert sh["type"] != "none"
    none = next(r for r in rows if r["shaper"]["type"] == "none")
    assert none["step_pct"] > 50 and min(r["score"] for r in rows) < none["score"]
    # a well-damped mode: little ringing to remove, so the longest shaper's delay buys
    # nothing and it is not chosen
    damped = LinearDynamics(TS, 0, 0.0, ((2 * np.pi * 150.0, 0.7),), (1.0,), {"rel_wn": 0.002})
    sh, rows = choose_shaper(damped, {"wn": 2 * np.pi * 150.0, "zeta": 0.7}, {}, refs)
    assert sh["type"] != "zvd"
    zvd = next(r for r in rows if r["shaper"]["type"] == "zvd")
    assert zvd["periodic_pct"] > min(r["periodic_pct"] for r in rows) + 0.2


def test_the_predicted_error_grows_with_the_shapers_delay_and_the_detuning():
    refs = _triangles()
    dyn = LinearDynamics(TS, 1, 0.5, ((2 * np.pi * 200.0, 0.02),), (1.0,), {"rel_wn": 0.0})
    mode = {"wn": 2 * np.pi * 200.0, "zeta": 0.02}
    zv = predicted_errors({"type": "zv", **mode}, dyn, refs, 0.0)
    zvd = predicted_errors({"type": "zvd", **mode}, dyn, refs, 0.0)
    assert zvd["periodic_pct"] > zv["periodic_pct"] > 0
    assert zv["step_pct"] < 1.0  # the exact mode: no ringing left but the lag's
    assert predicted_errors({"type": "zv", **mode}, dyn, refs, 0.1)["step_pct"] > 2 * zv["step_pct"]


def test_predicted_is_an_option_and_the_sequential_path_takes_it_as_auto():
    from piezo_openloop.identify.joint_workflow import shaper_type
    from piezo_openloop.identify.options import IdentifyOptions

    assert IdentifyOptions(shaper="predicted").shaper == "predicted"
    for sig in ({"rel_wn": 0.001, "zeta": 0.001}, {"rel_wn": 0.05, "zeta": 0.001}):
        assert shaper_type("predicted", sig, 0.02) == shaper_type("auto", sig, 0.02)
