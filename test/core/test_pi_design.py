"""Thesis chapter 3 numbers reproduced from the docs/models.md s.5 parameter table alone."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from piezo_openloop.core.phs import (
    THESIS_PHS_PARAMS,
    linearised_phs_state_space,
    reduce_phs_model,
)
from piezo_openloop.core.pi_design import (
    THESIS_DESIGN1_GAINS,
    THESIS_DESIGN1_POLES,
    THESIS_DESIGN2_GAINS,
    THESIS_STEP_MODEL,
    closed_loop_poles,
    global_stability_bound,
    pi_augmented_matrix,
    pi_closed_loop_tf,
    place_pi_poles,
    second_order_params,
)

P = THESIS_PHS_PARAMS


def reduced():
    return reduce_phs_model(P["M"], P["k"], P["b"], P["alpha"], P["g"][0], P["g"][1])


def test_reduced_model_matches_eq_3_9():
    num, den = reduced()
    assert num[0] == pytest.approx(45.64, abs=0.005)
    assert den[0] == 1.0
    assert den[1] == pytest.approx(22017, abs=1.0)
    assert den[2] == pytest.approx(2.422e7, rel=5e-4)
    poles = np.sort(np.roots(den).real)
    assert poles[0] == pytest.approx(-2.09e4, rel=5e-3)
    assert poles[1] == pytest.approx(-1.16e3, rel=5e-3)


def test_reduced_model_zeta_eq_3_26():
    wn, zeta, gain = second_order_params(*reduced())
    assert wn == pytest.approx(np.sqrt(P["k"] / P["M"]), rel=1e-12)
    assert zeta == pytest.approx(2.24, abs=0.005)
    assert gain == pytest.approx(P["alpha"] / P["k"], rel=1e-12)


def test_design1_closed_loop_poles_eq_3_13():
    poles = closed_loop_poles(*reduced(), *THESIS_DESIGN1_GAINS)
    assert np.all(np.abs(poles.imag) == 0.0)
    np.testing.assert_allclose(poles.real, THESIS_DESIGN1_POLES, rtol=0.015)


def test_design1_printed_poles_sum_to_a_different_plant():
    # Documented discrepancy: eq. 3.10 and eq. 3.13 both sum to -21885 (the tool's plant),
    # eq. 3.9 has a1 = 22017; our poles sum to -a1 exactly.
    assert sum(THESIS_DESIGN1_POLES) == pytest.approx(-21885, abs=1)
    num, den = reduced()
    assert np.sum(closed_loop_poles(num, den, *THESIS_DESIGN1_GAINS)).real == pytest.approx(
        -den[1], rel=1e-9
    )


def test_design1_gains_from_printed_poles():
    kp, ki = place_pi_poles(*reduced(), THESIS_DESIGN1_POLES)
    assert kp == pytest.approx(THESIS_DESIGN1_GAINS[0], rel=3e-3)
    assert ki == pytest.approx(THESIS_DESIGN1_GAINS[1], rel=3e-3)


@pytest.mark.parametrize(
    "plant, gains",
    [(None, THESIS_DESIGN1_GAINS), (THESIS_STEP_MODEL, THESIS_DESIGN2_GAINS)],
)
def test_place_pi_poles_round_trip(plant, gains):
    num, den = reduced() if plant is None else plant
    poles = closed_loop_poles(num, den, *gains)
    kp, ki = place_pi_poles(num, den, poles, sum_rtol=1e-9)
    assert kp == pytest.approx(gains[0], rel=1e-9)
    assert ki == pytest.approx(gains[1], rel=1e-9)


def test_place_pi_poles_rejects_impossible_sum_and_bad_pairs():
    with pytest.raises(ValueError, match="pole sum"):
        place_pi_poles(*reduced(), [-1e3, -2e3, -3e3])
    with pytest.raises(ValueError, match="conjugate"):
        place_pi_poles(*reduced(), [-2e4 + 5j, -1e3, -1017.0])
    with pytest.raises(ValueError, match="poles"):
        place_pi_poles(*reduced(), [-1.0, -2.0])
    with pytest.raises(ValueError, match="num"):
        place_pi_poles([1.0, 2.0], [1.0, 2.0, 3.0], [-1, -1, -0.0])


def test_step_model_parameters_eq_3_27():
    wn, zeta, gain = second_order_params(*THESIS_STEP_MODEL)
    assert wn == pytest.approx(3089, abs=1)
    assert zeta == pytest.approx(0.41, abs=0.005)
    assert gain == pytest.approx(16.78 / 9.539e6)


def test_design2_poles_and_no_overshoot():
    num, den = THESIS_STEP_MODEL
    poles = closed_loop_poles(num, den, *THESIS_DESIGN2_GAINS)
    assert np.all(poles.real < 0)
    dominant = poles[np.argmax(poles.real)]
    assert dominant.imag == 0.0
    assert dominant.real == pytest.approx(-336.0, rel=1e-3)
    t = np.linspace(0.0, 0.05, 20001)
    _, y = scipy.signal.step(
        scipy.signal.lti(*pi_closed_loop_tf(num, den, *THESIS_DESIGN2_GAINS)), T=t
    )
    assert y.max() < 1.0 + 1e-4  # over-damped as claimed in the thesis
    assert y[-1] == pytest.approx(1.0, abs=1e-3)


def test_design1_step_has_no_overshoot_on_reduced_model():
    t = np.linspace(0.0, 0.02, 20001)
    tf = pi_closed_loop_tf(*reduced(), *THESIS_DESIGN1_GAINS)
    _, y = scipy.signal.step(scipy.signal.lti(*tf), T=t)
    assert y.max() < 1.0 + 1e-6
    assert y[-1] == pytest.approx(1.0, abs=1e-4)


def test_linearised_state_space_layout():
    A, B = linearised_phs_state_space(P)
    assert A.shape == (4, 4) and B.shape == (4, 1)
    np.testing.assert_array_equal(B.ravel(), [0, 0, 0, P["alpha"]])
    assert A[0, 0] == pytest.approx(-P["g"][0] / P["C"][0])
    assert A[2, 3] == pytest.approx(1 / P["M"])  # dq/dt = p / M: q is state 2
    assert A[3, 2] == -P["k"]
    assert A[3, 1] == pytest.approx(-P["alpha"] / P["C"][1])
    # Quasi-static reduction of this A gives the eq. 3.9 denominator back.
    num, den = reduced()
    s = 1j * 50.0
    x = np.linalg.solve(s * np.eye(4) - A, B).ravel()
    g_full_lowfreq = x[2]
    g_red = num[0] / np.polyval(den, s)
    assert abs(g_full_lowfreq - g_red) / abs(g_red) < 0.02


def test_global_stability_eq_3_31():
    A, B = linearised_phs_state_space(P)
    max_eig, bound = global_stability_bound(A, B, *THESIS_DESIGN1_GAINS)
    assert max_eig == pytest.approx(0.022653084227172, rel=1e-6)
    assert bound == pytest.approx(22.072, abs=1e-3)
    assert bound > max(P["g"])
    Acl = pi_augmented_matrix(A, B, *THESIS_DESIGN1_GAINS)
    Pm = scipy.linalg.solve_continuous_lyapunov(Acl.T, -np.eye(5))
    eigs = np.sort(np.linalg.eigvals(Pm @ np.diag([1.0, 1, 0, 0, 0])).real)
    assert eigs[-2] == pytest.approx(1.458464736e-6, rel=1e-5)
    assert np.all(np.abs(eigs[:3]) < 1e-12)


def test_global_stability_rejects_unstable_loop():
    A, B = linearised_phs_state_space(P)
    with pytest.raises(ValueError, match="Hurwitz"):
        global_stability_bound(A, B, -1e6, 1e8)


def test_full_linear_loop_is_lightly_damped():
    # docs/models.md s.5 note: with the hysterons in the 4th-order model the design-1 loop has
    # a lightly damped complex pair (the thesis's overshoot on the real plant).
    A, B = linearised_phs_state_space(P)
    eig = np.linalg.eigvals(pi_augmented_matrix(A, B, *THESIS_DESIGN1_GAINS))
    cplx = eig[np.abs(eig.imag) > 0]
    zeta = -cplx.real / np.abs(cplx)
    assert cplx.size == 2 and zeta.max() < 0.25


def test_bad_arguments_name_the_culprit():
    with pytest.raises(ValueError, match="g2"):
        reduce_phs_model(1e-3, 1e4, 1.0, 0.05, 0.6, 0.0)
    with pytest.raises(ValueError, match="params is missing 'C'"):
        linearised_phs_state_space({"M": 1, "k": 1, "b": 1, "alpha": 1, "g": [1]})
    with pytest.raises(ValueError, match="den"):
        second_order_params([1.0], [1.0, 2.0])
