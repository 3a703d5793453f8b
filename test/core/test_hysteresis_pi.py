"""Play operator and Prandtl-Ishlinskii model: exactness of process, inverse, loading curve."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import (
    PrandtlIshlinskii,
    play_operator,
    play_operator_matrix,
)
from piezo_openloop.core.hysteresis import play as play_module


def _play_loop(x, r, z0):
    out, z = [], z0
    for v in x:
        z = max(v - r, min(v + r, z))
        out.append(z)
    return np.array(out)


def _random_walk(rng, n, scale=10.0):
    """Random sequence with many reversals and occasional large jumps."""
    steps = rng.normal(size=n) * rng.choice([0.1, 1.0, 5.0], size=n)
    return scale * np.tanh(np.cumsum(steps) / 20.0) + rng.normal(size=n)


def _random_pi(rng, n_ops, offset=0.0, random_state=True):
    r = np.concatenate([[0.0], np.sort(rng.uniform(0.2, 15.0, n_ops - 1))])
    w = rng.uniform(0.05, 1.0, n_ops)
    w[0] = rng.uniform(1.0, 2.0)
    w[1:] *= rng.choice([-0.15, 1.0], size=n_ops - 1)  # some negative weights
    big_w = np.cumsum(w)
    assert np.all(big_w > 0)
    z0 = None
    if random_state:
        # admissible: history of a random walk from a random start
        p = PrandtlIshlinskii(r, w)
        p.process(rng.normal(size=200).cumsum())
        z0 = p.state
    return PrandtlIshlinskii(r, w, offset=offset, initial_state=z0)


@pytest.mark.parametrize("seed", range(4))
def test_play_operator_batch_equals_recursion_bitwise(seed):
    rng = np.random.default_rng(seed)
    x = _random_walk(rng, 20000)  # > one scan chunk
    r, z0 = rng.uniform(0, 5), rng.uniform(-3, 3)
    assert np.array_equal(play_operator(x, r, z0), _play_loop(x, r, z0))


def _stretches(rng, n_runs):
    """Monotone stretches of random length and slope with flat holds between them (the
    way the triangle, staircase and sweep records reverse: seldom)."""
    parts = []
    for _ in range(n_runs):
        k = int(rng.integers(20, 400))
        parts += [rng.uniform(-1.0, 1.0) * np.ones(k), np.zeros(int(rng.integers(0, 50)))]
    return 20.0 * np.cumsum(np.concatenate(parts)) / 100.0


@pytest.mark.parametrize("seed", range(4))
def test_play_operator_on_monotone_stretches_equals_recursion_bitwise(seed):
    """The stretch-by-stretch way (inputs that seldom reverse) gives the recursion's values
    bit for bit, from initial states inside and outside the band |z - x(0)| <= r, and
    from a flat start; the random walk above reverses too often and takes the scan."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([np.full(30, 1.5), _stretches(rng, 60)])
    r = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 15.0, 11))])
    z0 = rng.uniform(-40.0, 40.0, r.size)
    assert play_module._monotone_runs(x) is not None
    assert play_module._monotone_runs(_random_walk(rng, 2000)) is None
    z = play_operator_matrix(x, r, z0)
    for row, ri, zi in zip(z, r, z0, strict=True):
        assert np.array_equal(row, _play_loop(x, ri, zi))
    flat = play_operator_matrix(np.full(100, 2.0), [1.0], [9.0])[0]
    assert np.array_equal(flat, np.full(100, 3.0))


def test_play_operator_matrix_rows_and_bad_threshold():
    x = np.array([0.0, 2.0, 1.0, -3.0, 0.5])
    z = play_operator_matrix(x, [0.0, 1.0], [5.0, 0.0])
    assert np.array_equal(z[0], x)
    np.testing.assert_array_equal(z[1], [0.0, 1.0, 1.0, -2.0, -0.5])
    with pytest.raises(ValueError, match="r"):
        play_operator(x, -1.0)


def test_pi_matches_definition_and_step_equals_process():
    rng = np.random.default_rng(7)
    pi = _random_pi(rng, 16, offset=0.3)
    x = _random_walk(rng, 12000)
    expected = pi.offset + sum(
        w * (x if i == 0 else _play_loop(x, r, z))
        for i, (r, w, z) in enumerate(zip(pi.thresholds, pi.weights, pi.initial_state, strict=True))
    )
    y_batch = pi.process(x)
    state_after_batch = pi.state
    pi.reset()
    y_step = np.array([pi.step(v) for v in x])
    np.testing.assert_allclose(y_batch, expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))
    assert np.array_equal(y_batch, y_step)
    assert np.array_equal(state_after_batch, pi.state)
    # process continues from the current state
    pi.reset()
    split = np.concatenate([pi.process(x[:5000]), pi.process(x[5000:])])
    assert np.array_equal(split, y_batch)


def test_loading_curve_slopes_are_cumulative_weights():
    pi = PrandtlIshlinskii([0.0, 1.0, 3.0], [2.0, 0.5, 1.0], offset=0.1)
    xs = np.array([0.5, 2.0, 4.0])
    np.testing.assert_allclose(pi.loading_curve(xs), [0.1 + 1.0, 0.1 + 4.5, 0.1 + 10.5])
    assert pi.loading_curve(-2.0) == pytest.approx(0.1 - 4.5)
    x = np.linspace(0.0, 4.0, 401)  # monotone from the zero state
    np.testing.assert_allclose(pi.process(x), pi.loading_curve(x), atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_inverse_is_exact_both_ways_from_random_initial_states(seed):
    rng = np.random.default_rng(100 + seed)
    pi = _random_pi(rng, int(rng.integers(2, 17)), offset=rng.normal())
    x = _random_walk(rng, 5000)
    inv = pi.inverse()
    x_back = inv.process(pi.process(x))
    assert np.max(np.abs(x_back - x)) <= 1e-12 * np.max(np.abs(x))
    pi.reset()
    inv.reset()
    y = _random_walk(rng, 5000, scale=20.0)
    y_back = pi.process(inv.process(y))
    assert np.max(np.abs(y_back - y)) <= 1e-12 * np.max(np.abs(y))
    # stepping gives the same as the batch
    pi.reset()
    inv.reset()
    stepped = np.array([inv.step(pi.step(v)) for v in x[:500]])
    assert np.max(np.abs(stepped - x[:500])) <= 1e-12 * np.max(np.abs(x))


def test_inverse_of_inverse_is_the_model_and_slopes_are_reciprocal():
    rng = np.random.default_rng(3)
    pi = _random_pi(rng, 8, offset=-0.7)
    inv = pi.inverse()
    np.testing.assert_allclose(inv.cumulative_weights, 1.0 / pi.cumulative_weights, rtol=1e-12)
    np.testing.assert_allclose(inv.thresholds, pi.loading_curve(pi.thresholds) - pi.offset)
    back = inv.inverse()
    np.testing.assert_allclose(back.weights, pi.weights, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(back.thresholds, pi.thresholds, atol=1e-12)
    np.testing.assert_allclose(back.initial_state[1:], pi.initial_state[1:], atol=1e-12)
    assert back.offset == pytest.approx(pi.offset, abs=1e-12)


def test_inverse_follows_current_state():
    rng = np.random.default_rng(11)
    pi = _random_pi(rng, 6, random_state=False)
    x = _random_walk(rng, 3000)
    y = pi.process(x)
    pi.reset()
    pi.process(x[:1000])
    inv = pi.inverse(current_state=True)  # takes over after 1000 samples
    np.testing.assert_allclose(inv.process(y[1000:]), x[1000:], atol=1e-11)
    inv.reset()  # back to the transform of the initial state
    np.testing.assert_allclose(inv.process(y), x, atol=1e-11)


def test_inverse_rejects_non_monotone_and_inadmissible_state():
    with pytest.raises(ValueError, match="W_1"):
        PrandtlIshlinskii([0.0, 1.0], [1.0, -1.0]).inverse()
    with pytest.raises(ValueError, match="initial_state"):
        PrandtlIshlinskii([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], initial_state=[0, 5.0, -5.0]).inverse()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"thresholds": [0.5, 1.0], "weights": [1.0, 1.0]}, "thresholds"),
        ({"thresholds": [0.0, 2.0, 1.0], "weights": [1.0, 1.0, 1.0]}, "thresholds"),
        ({"thresholds": [0.0, 1.0], "weights": [1.0]}, "weights"),
        ({"thresholds": [0.0, 1.0], "weights": [1.0, 1.0], "initial_state": [0.0]}, "initial"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PrandtlIshlinskii(**kwargs)
