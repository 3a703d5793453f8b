"""The peer identification (issue 23's standing baseline, ``identify/peer.py``): its play
operators are the project's, its PI is recovered by NNLS and inverted exactly by the
chain, its ZV shaper's wn comes within 1 % of a clean mode, it tares the sensor offset."""

from __future__ import annotations

import itertools

import numpy as np

from piezo_openloop.core.hysteresis import HysteresisCompensator, hysteresis_from_params
from piezo_openloop.core.hysteresis.play import play_operator_matrix
from piezo_openloop.identify import peer
from piezo_openloop.io.run_data import RunData
from piezo_openloop.workflows.studies.foreign_plants import mode_output

FS = 1000.0


def _drive() -> np.ndarray:
    """From rest (0 V): triangles of 30, 60, 100 V and minor loops, back to rest."""
    pts = [0, 30, 0, 60, 0, 100, 30, 70, 40, 60, 0]
    return np.concatenate(
        [np.linspace(a, b, 400, endpoint=False) for a, b in itertools.pairwise(pts)] + [[0.0]]
    )


def test_play_outputs_equal_the_projects_play_operators():
    rng = np.random.default_rng(3)
    v = np.cumsum(rng.normal(0, 1.0, 3000))  # many reversals, flat samples too
    v[100:150] = v[100]
    r = np.array([0.0, 0.5, 2.0, 7.0])
    for z0 in (0.0, v[0] + 3.0):
        np.testing.assert_array_equal(peer.play_outputs(v, r, z0), play_operator_matrix(v, r, z0))


def test_fit_recovers_a_pi_and_the_chain_inverts_it_exactly():
    v = _drive()
    r = np.ptp(v) * np.arange(peer.N_OPERATORS) / peer.N_OPERATORS
    w = np.array([0.4, 0.3, 0.0, 0.2, 0.1, 0.0, 0.05, 0.0, 0.02, 0.01]) * 1e-6
    truth = hysteresis_from_params(
        {"type": "pi", "thresholds": list(r), "weights": list(w), "offset": 2e-6}
    )
    params = peer.fit_pi(v, truth.process(v), 0.0)
    assert params["type"] == "pi"
    np.testing.assert_allclose(params["weights"], w, rtol=1e-6, atol=1e-13)
    assert abs(params["offset"] - 2e-6) < 1e-12
    # the chain's inverse (HysteresisCompensator) is exact: forward(inverse(y)) == y
    y_ref = 40e-6 * (1 - np.cos(np.linspace(0, 6 * np.pi, 2000))) + 5e-6
    v_comp = HysteresisCompensator.from_params(params).process(y_ref)
    back = hysteresis_from_params(params).process(v_comp)
    assert np.max(np.abs(back - y_ref)) < 1e-12


def test_ring_mode_finds_a_clean_second_order_mode_within_one_percent():
    fs, f, zeta = 10000.0, 500.0, 0.02
    y = mode_output(np.r_[0.0, np.ones(3000)], f, zeta, 1 / fs)[1:] * 30e-6
    t = np.arange(y.size) / fs
    wn, z = peer.ring_mode(t, y, fs)
    assert abs(wn / (2 * np.pi * f) - 1) < 0.01
    assert abs(z / zeta - 1) < 0.2


def test_identify_peer_tares_the_offset_and_writes_identify_s_format():
    v = _drive()
    r = np.ptp(v) * np.arange(peer.N_OPERATORS) / peer.N_OPERATORS
    w = np.array([0.5, 0.3, 0.1, 0.05, 0, 0, 0, 0, 0, 0]) * 1e-6
    model = hysteresis_from_params({"type": "pi", "thresholds": list(r), "weights": list(w)})
    offset = -3e-6  # the sensor's: a user zeroes it at rest
    hyst = RunData(time=np.arange(v.size) / FS, drive_voltage=v,
                   displacement=model.process(v) + offset, sample_rate_hz=FS)  # fmt: skip
    step_v = np.r_[np.zeros(500), np.full(2000, 50.0)]
    model.reset()  # each record from rest
    ring = mode_output(model.process(step_v), 120.0, 0.03, 1 / FS)
    step = RunData(time=np.arange(step_v.size) / FS, drive_voltage=step_v,
                   displacement=ring + offset, sample_rate_hz=FS)  # fmt: skip
    params = peer.identify_peer([("hysteresis", hyst), ("dynamics", step)])
    assert set(params) == {"hysteresis", "shaper", "static_gain_m_per_v"}
    assert abs(params["hysteresis"]["offset"]) < 1e-12  # the offset was tared away
    assert params["shaper"]["type"] == "zv"
    assert abs(params["shaper"]["wn"] / (2 * np.pi * 120.0) - 1) < 0.01
    assert params["static_gain_m_per_v"] > 0
