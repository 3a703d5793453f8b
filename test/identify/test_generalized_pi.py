"""The generalized PI in identification (issue 23 item 2): chosen by ``auto`` on held-out
records where the rising and falling branches curve differently, not where a plain PI
draws the loops; ``hysteresis_model=generalized_pi`` forces it; its model file runs
through the offline chain (``feedforward``, the hysteresis_inverse stage)."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.core.hysteresis import GeneralizedPrandtlIshlinskii, PrandtlIshlinskii
from piezo_openloop.identify import identify_model, read_model, write_model
from piezo_openloop.identify.linear_fit import kelvin_voigt_states
from piezo_openloop.identify.plan import planned_drives
from piezo_openloop.io.run_data import RunData

FS = 200.0  # the plan then asks for hysteresis and creep records only (no dynamics)
V_MIN, V_MAX = -20.0, 120.0
R = np.arange(8) * 15.0  # V: the candidate's uniform thresholds (rest 0 V, reach 120 V)
W = np.r_[0.3e-6, np.linspace(0.14e-6, 0.03e-6, 7)]  # m/V
KNOTS = np.column_stack([np.full(R.size, -300.0), np.full(R.size, 300.0)])
#: rising branch bent down, falling branch up: loops no (shaped) PI draws
CURVED = GeneralizedPrandtlIshlinskii(R, KNOTS, W[:, None], (V_MIN, V_MAX), (-0.35, 0.35))
PLAIN = PrandtlIshlinskii(R, W)
CREEP = (0.03, 2.0)  # gain, time constant (s): one Kelvin-Voigt element after H
NOISE_M = 20e-9
#: the worst error (% of stroke) the feedforward of an unseen triangle may have on the
#: curved actuator through the identified generalized PI (measured 1.34 %)
FEEDFORWARD_BAR_PCT = 2.0


def _plant(h_model, v: np.ndarray, seed: int) -> np.ndarray:
    """H from rest (0 V, state 0) -> Kelvin-Voigt creep -> noise (m), 0 at rest."""
    h_model.reset()
    h = h_model.process(np.concatenate([[0.0], v]))
    h = h - h[0]
    g, tau = CREEP
    y = h + g * (kelvin_voigt_states(h, [tau], 1 / FS)[0] - h[0])
    return y[1:] + NOISE_M * np.random.default_rng(seed).standard_normal(v.size)


def _runs(h_model) -> list[tuple[str, RunData]]:
    out = []
    for i, (name, (part, v)) in enumerate(planned_drives(V_MIN, V_MAX, FS).items()):
        v = np.asarray(v, dtype=float)
        run = RunData(time=np.arange(v.size) / FS, voltage_command=v, drive_voltage=v,
                      displacement=_plant(h_model, v, 10 + i), sample_rate_hz=FS,
                      source=f"{name}.csv")  # fmt: skip
        out.append((part, run))
    return out


def _chosen(model) -> str:
    return model.details["hysteresis"]["joint"]["chosen"]


@pytest.fixture(scope="module")
def curved_model():
    runs = _runs(CURVED)
    assert {p for p, _ in runs} == {"hysteresis", "creep"}
    return identify_model(runs, ["hysteresis", "creep"], {"hysteresis_model": "auto"})


def test_auto_picks_the_generalized_pi_where_the_branches_curve_differently(curved_model):
    assert curved_model.params["hysteresis"]["type"] == "generalized_pi", _chosen(curved_model)
    c_u, c_d = curved_model.params["hysteresis"]["curvature"]
    assert c_u < c_d  # the rising envelope below the falling one, as the actuator's
    rows = curved_model.details["hysteresis"]["joint"]["candidates"]
    best = {r["label"].split()[0]: r["held_out_max_error_pct"] for r in rows[::-1]}
    assert best["generalized_pi"] < min(best["pi"], best["shaped_pi"])


def test_auto_does_not_pick_it_on_a_plain_pi_actuator():
    model = identify_model(_runs(PLAIN), ["hysteresis", "creep"], {"hysteresis_model": "auto"})
    assert model.params["hysteresis"]["type"] != "generalized_pi", _chosen(model)
    labels = [r["label"] for r in model.details["hysteresis"]["joint"]["candidates"]]
    assert any(lab.startswith("generalized_pi") for lab in labels)  # it was a candidate


def test_the_option_forces_it_even_on_hysteresis_records_alone():
    runs = [(p, r) for p, r in _runs(PLAIN) if p == "hysteresis"]
    model = identify_model(runs, ["hysteresis"], {"hysteresis_model": "generalized_pi"})
    assert model.params["hysteresis"]["type"] == "generalized_pi"
    assert [r["label"] for r in model.details["hysteresis"]["joint"]["candidates"]] == [
        "generalized_pi n=8 x 6 knots"
    ]


def test_its_model_file_runs_through_the_offline_chain(curved_model, tmp_path):
    path = tmp_path / "model.yaml"
    write_model(curved_model, path)
    back = read_model(path)
    assert back.params["hysteresis"] == curved_model.params["hysteresis"]
    t = np.arange(0, 20.0, 1 / FS)
    ref = 10e-6 + 25e-6 * (1 - np.abs(2 * ((t / 5.0) % 1.0) - 1))  # unseen amplitude, period
    ref_csv, drive_csv = tmp_path / "ref.csv", tmp_path / "drive.csv"
    np.savetxt(ref_csv, np.column_stack([t, ref]), delimiter=",", header="time,reference",
               comments="")  # fmt: skip
    args = ["feedforward", "--model", str(path), "--reference", str(ref_csv), "--out",
            str(drive_csv), "--stages", "creep_compensator,hysteresis_inverse",
            "--default-limits"]  # fmt: skip
    assert main(args) == 0
    lines = [ln for ln in drive_csv.read_text(encoding="utf-8").splitlines() if ln[:1] != "#"]
    names = [n.strip() for n in lines[0].split(",")]
    v = np.loadtxt(lines[1:], delimiter=",", ndmin=2)[:, names.index("voltage")]
    err = _plant(CURVED, v, 99)[t >= 5.0] - ref[t >= 5.0]
    worst = 100 * float(np.max(np.abs(err))) / float(np.ptp(ref))
    print(f"generalized PI, feedforward of an unseen triangle: worst {worst:.2f} % of stroke")
    assert worst <= FEEDFORWARD_BAR_PCT


def test_simulate_runs_its_inverse_in_the_hysteresis_inverse_stage(curved_model, tmp_path):
    """The offline graph (default plant and scenario) with the model file on the
    hysteresis_inverse stage alone: the drive is the compensator's inverse of the
    reference, sample for sample but where the driver limits it."""
    from piezo_openloop.core.hysteresis import HysteresisCompensator

    path, out = tmp_path / "model.yaml", tmp_path / "sim.csv"
    write_model(curved_model, path)
    args = ["simulate", "--set", f"hysteresis_inverse:model_file={path}", "--bypass",
            "input_shaper,creep_compensator", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    lines = [ln for ln in out.read_text(encoding="utf-8").splitlines() if ln[:1] != "#"]
    names = [n.strip() for n in lines[0].split(",")]
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    ref, volt = data[:, names.index("reference")], data[:, names.index("voltage")]
    expected = HysteresisCompensator.from_params(curved_model.params["hysteresis"]).process(ref)
    assert np.ptp(expected) > 50.0  # the scenario moves the drive
    same = np.abs(volt - expected) <= 1e-9
    assert same.mean() >= 0.99  # all but the step's first sample (the driver's slew limit)
