"""The forward model identified as one (issue 23, docs/models.md s.1 "One forward model"):
the linear part, the joint hysteresis and creep weights, the held-out choice, the plan."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import PrandtlIshlinskii
from piezo_openloop.identify.joint import JointCandidate, JointRecord, fit_joint, predict
from piezo_openloop.identify.joint_workflow import PEER, identify_joint, shaper_type
from piezo_openloop.identify.linear_fit import LinearDynamics, fit_linear_dynamics
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.plan import planned_drives
from piezo_openloop.io.run_data import RunData

FS = 5000.0
TS = 1.0 / FS
TRUE_L = LinearDynamics(TS, 1, float(np.exp(-1 / 2.0)), ((2 * np.pi * 380, 0.02),
                        (2 * np.pi * 1150, 0.01)), (0.8, 0.2))  # fmt: skip
PI = PrandtlIshlinskii([0.0, 10.0, 25.0, 45.0], [0.6e-6, 0.2e-6, 0.15e-6, 0.1e-6])
KV = ((0.04, 0.5), (0.03, 8.0))  # (gain, tau s): creep after the hysteresis
OFFSET = 2.5e-6


def _plant(v: np.ndarray, noise: float, seed: int) -> np.ndarray:
    """PI -> Kelvin-Voigt creep -> L (dead time, lag, two parallel modes) + offset + noise:
    the structure the joint model has, with known parts (m)."""
    PI.reset()
    h = PI.process(v)
    y = h.copy()
    for g, tau in KV:
        q = np.exp(-TS / tau)
        x = np.zeros_like(h)
        for k in range(1, h.size):
            x[k] = q * x[k - 1] + (1 - q) * h[k - 1]
        y += g * x
    y = TRUE_L.apply(y[None, :])[0]
    return y + OFFSET + noise * np.random.default_rng(seed).standard_normal(v.size)


def test_linear_part_recovers_the_first_mode_beside_a_lag_and_a_second_mode():
    lv = np.repeat([0.0, 30.0, 60.0, 45.0, 80.0, 20.0, 50.0], int(0.3 * FS))
    y = _plant(lv, 0.0, 0) - OFFSET
    PI.reset()
    u = PI.process(lv)  # the static map's prediction: the hysteresis is known here
    dyn = fit_linear_dynamics([(u, y)], TS)
    w1, z1 = dyn.modes[0]
    assert abs(w1 / TRUE_L.modes[0][0] - 1) < 0.005
    assert abs(z1 / 0.02 - 1) < 0.1
    # the lag, the dead time and a second mode above fs/8 trade against each other (a
    # 1150 Hz mode at 5 kHz: 4.3 samples per period); the first mode does not
    assert 0 < dyn.sigmas["wn"] < 0.01 * w1


def test_linear_part_ignores_the_static_error_of_each_level():
    """A static map that is wrong by 10 % at every other level: the step columns absorb
    it, the mode is still found (a staircase through an unknown hysteresis)."""
    lv = np.repeat([0.0, 30.0, 60.0, 45.0, 80.0, 20.0, 50.0], int(0.3 * FS))
    PI.reset()
    u = PI.process(lv)
    wrong = u * np.where((np.arange(u.size) // int(0.3 * FS)) % 2 == 0, 1.0, 1.1)
    dyn = fit_linear_dynamics([(wrong, _plant(lv, 20e-9, 1))], TS)
    assert abs(dyn.modes[0][0] / TRUE_L.modes[0][0] - 1) < 0.01


def _plan_runs(noise: float = 20e-9):
    runs = []
    for i, (name, (part, v)) in enumerate(planned_drives(-10.0, 90.0, FS).items()):
        if name == "creep":
            v = v[: int(21 * FS)]  # a 20 s hold: enough for the 8 s element, cheaper
        t = np.arange(v.size) / FS
        y = _plant(v, noise, 10 + i)
        runs.append((part, RunData(time=t, voltage_command=v, drive_voltage=v,
                                   displacement=y, sample_rate_hz=FS, source=name)))  # fmt: skip
    return runs


@pytest.fixture(scope="module")
def joint_model():
    runs = _plan_runs()
    assigned: dict = {}
    for part, run in runs:
        assigned.setdefault(part, []).append((run.source, run))
    opts = IdentifyOptions(hysteresis_model="auto", shaper="auto", min_hold_s=15.0)
    return identify_joint(assigned, opts), runs


def test_joint_fit_finds_the_modes_the_tares_and_a_model_near_zero_at_rest(joint_model):
    (params, _fits, details), _ = joint_model
    assert abs(params["shaper"]["wn"] / TRUE_L.modes[0][0] - 1) < 0.01
    for name, off in details["hysteresis"]["sensor_offsets_m"].items():
        assert abs(off - OFFSET) < 0.3e-6, (name, off)  # a tare, estimated per record
    from piezo_openloop.core.hysteresis import hysteresis_from_params

    h = hysteresis_from_params(params["hysteresis"])
    # H(rest) is the loops' level above the tared rest reading, fitted with the weights:
    # on this PI plant (0 at rest) it comes out near 0
    stroke = details["hysteresis"]["stroke_m"]
    assert abs(float(h.process(np.array([0.0]))[0])) < 1e-3 * stroke
    assert sum(params["creep"]["gcr"]["weights"]) == pytest.approx(0.07, abs=0.02)


def test_the_simple_methods_structure_is_a_candidate_and_never_beats_the_choice(joint_model):
    (_, _, details), _ = joint_model
    rows = details["hysteresis"]["joint"]["candidates"]
    peer = next(r for r in rows if r["label"] == PEER.label())
    chosen = next(r for r in rows if r["chosen"])
    assert chosen["held_out_max_error_pct"] <= peer["held_out_max_error_pct"] + 0.02
    # a PI plant (thresholds 0, 10, 25, 45 V: not the candidates' uniform ones)
    assert chosen["held_out_max_error_pct"] < 1.5


def test_joint_prediction_of_a_record_it_was_not_fitted_on():
    runs = _plan_runs()
    recs = [JointRecord(r.source, r.voltage, r.displacement, TS, p, 0.0) for p, r in runs]
    held = next(r for r in recs if r.name == "rates")
    fit, _ = fit_joint(JointCandidate("pi", 10), [r for r in recs if r is not held], TRUE_L)
    e = held.y - OFFSET - predict(fit, held, TRUE_L)
    assert np.max(np.abs(e)) < 0.02 * np.ptp(held.y)


def test_plan_drives_start_and_end_at_rest_and_respect_the_guard_and_the_mode():
    drives = planned_drives(-20.0, 120.0, 5000.0, max_amplitude_v=2.0, first_mode_hz=60.0)
    assert set(drives) == {"hysteresis", "rates", "creep", "step_train", "small_signal"}
    for name, (_, v) in drives.items():
        assert v[0] == 0.0, name
        if name != "creep":
            assert v[-1] == 0.0, name
    prbs = drives["small_signal"][1]
    jumps = np.abs(np.diff(prbs))
    assert np.max(jumps) <= 2 * 0.8 * 2.0 + 1e-9  # the PRBS swing stays below the guard's
    # a 60 Hz mode caps the triangle rates at 6 Hz: no 10 Hz triangle
    rates = drives["rates"][1]
    slope = np.max(np.abs(np.diff(rates))) * 5000.0
    assert slope <= 2 * 140.0 * 4.0 * 1.001
    assert "step_train" not in planned_drives(0.0, 100.0, 500.0)


@pytest.mark.parametrize(
    ("option", "rel", "zeta_sigma", "kind"),
    [
        ("auto", 0.001, 0.001, "zv"),
        ("auto", 0.05, 0.001, "zvd"),
        ("auto", 0.001, 0.02, "zvd"),
        ("zvdd", 0.001, 0.001, "zvdd"),
    ],
)
def test_shaper_auto_takes_zv_only_for_a_mode_known_precisely(option, rel, zeta_sigma, kind):
    assert shaper_type(option, {"rel_wn": rel, "zeta": zeta_sigma}, 0.02) == kind


def test_an_uninformative_dynamics_record_never_asks_for_a_record_already_given():
    from piezo_openloop.identify.joint_workflow import _dynamics_advice

    d = planned_drives(0.0, 100.0, FS)
    steps = JointRecord("s", d["step_train"][1], d["step_train"][1], TS, "dynamics", 0.0)
    prbs = JointRecord("p", d["small_signal"][1], d["small_signal"][1], TS, "dynamics", 0.0)
    both = _dynamics_advice([steps, prbs])
    assert "were given" in both and not both.startswith("record")
    assert "small_signal" in _dynamics_advice([steps])
    assert "step_train" in _dynamics_advice([prbs])


def test_the_shaper_takes_a_second_mode_only_when_it_is_clear():
    from piezo_openloop.identify.joint_workflow import second_mode

    w1 = 2 * np.pi * 380

    def dyn(ratio=3.0, zeta2=0.01, share=0.2):
        return LinearDynamics(TS, 0, 0.0, ((w1, 0.02), (ratio * w1, zeta2)), (1 - share, share))

    assert second_mode(dyn(), TS) == {"wn2": 3.0 * w1, "zeta2": 0.01}
    assert second_mode(dyn(share=0.02), TS) == {}  # too small a share to ring
    assert second_mode(dyn(zeta2=0.1), TS) == {}  # well damped: the fit trading with the lag
    assert second_mode(dyn(ratio=1.3), TS) == {}  # next to the first
    assert second_mode(dyn(ratio=5.5), TS) == {}  # 2090 Hz: above 0.4 fs at 5 kHz
    assert second_mode(LinearDynamics(TS, 0, 0.0, ((w1, 0.02),), (1.0,)), TS) == {}


def test_the_records_and_frame_are_chosen_by_the_held_out_error_from_rest(joint_model):
    (_, _, details), _ = joint_model
    setups = details["hysteresis"]["joint"]["setups"]
    assert {(r["records"], r["frame"]) for r in setups} == {
        (a, b) for a in ("all", "no dynamics") for b in ("rest-anchored", "free offsets")
    }
    chosen = [r for r in setups if r.get("chosen")]
    assert len(chosen) == 1
    assert chosen[0]["held_out_from_rest_pct"] == min(r["held_out_from_rest_pct"] for r in setups)


def test_scattered_tares_leave_only_the_free_offsets():
    """Records played one after another on an actuator that was not relaxed in between
    (its remanence differs per record) have tares that disagree: no rest-anchored frame."""
    from piezo_openloop.identify.joint_workflow import relaxed_starts

    y = np.linspace(0.0, 50e-6, 100)

    def rec(tare):
        return JointRecord("r", np.zeros(100), y, TS, "hysteresis", 0.0, tare)

    assert relaxed_starts([rec(2.50e-6), rec(2.49e-6), rec(2.52e-6)])  # one sensor offset
    assert not relaxed_starts([rec(0.66e-6), rec(1.97e-6), rec(-0.30e-6)])  # 4.5 % apart
    assert not relaxed_starts([rec(None), rec(None)])  # nothing to anchor on


def test_the_model_file_keeps_the_linear_part_and_validate_scores_step_edges_with_it(
    joint_model, tmp_path
):
    from piezo_openloop.identify.linear_params import linear_from_params
    from piezo_openloop.identify.model_io import read_model, write_model
    from piezo_openloop.identify.validation import score_run
    from piezo_openloop.identify.workflow import IdentifiedModel

    (params, _, _), runs = joint_model
    write_model(IdentifiedModel(params=params, fits={}), tmp_path / "m.yaml")
    back = read_model(tmp_path / "m.yaml").params
    dyn = linear_from_params(back["linear"], TS)
    assert dyn.delay == TRUE_L.delay and len(dyn.modes) >= 1
    assert abs(dyn.modes[0][0] / TRUE_L.modes[0][0] - 1) < 0.01
    steps = next(r for p, r in runs if r.source == "step_train")
    with_l = score_run(back, steps, tare=True).parts["dynamics"]["max_pct"]
    mode_only = {k: v for k, v in back.items() if k != "linear"}
    without = score_run(mode_only, steps, tare=True).parts["dynamics"]["max_pct"]
    assert with_l < 0.8 * without, (with_l, without)  # the dead time and the lag
