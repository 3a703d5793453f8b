"""ChunkedStateSpace (core/block_lti.py) and the blocks whose process() uses it: equal to
their per-sample recursion to rounding, in any split into calls."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.block_lti import CHUNK, LFILTER_ABOVE, ChunkedStateSpace
from piezo_openloop.core.creep import KelvinVoigtCreep, LinearCreepCompensator
from piezo_openloop.plant.mechanics import ModalMechanics


def _recursion(a, b, c, d, x, u):
    y = np.empty(u.size)
    for k, uk in enumerate(u):
        y[k] = c @ x + d * uk
        x = a @ x + b * uk
    return y, x


@pytest.mark.parametrize("n", [1, CHUNK - 1, CHUNK, CHUNK + 1, 5 * CHUNK + 7])
def test_chunked_state_space_is_the_recursion(n):
    rng = np.random.default_rng(n)
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    a = q @ np.diag([0.999, 0.9, -0.5, 0.2]) @ q.T  # stable, not diagonal
    b, c, d = rng.normal(size=4), rng.normal(size=4), 0.3
    x0, u = rng.normal(size=4), rng.normal(size=n)
    ss = ChunkedStateSpace(a, b, c, d)
    y, x = ss.run(x0.copy(), u)
    y_ref, x_ref = _recursion(a, b, c, d, x0, u)
    assert np.max(np.abs(y - y_ref)) <= 1e-12 * np.max(np.abs(y_ref))
    assert np.max(np.abs(x - x_ref)) <= 1e-12 * np.max(np.abs(x_ref))
    # a sample's value does not depend on the samples after it in the call
    k = max(1, n // 2)
    assert np.array_equal(ss.run(x0.copy(), u[:k])[0], y[:k])


def _walk(n, seed=2):
    return np.cumsum(np.random.default_rng(seed).normal(0.0, 1e-7, n)) + 20e-6


@pytest.mark.parametrize("split", [1, 7, 100, 1000])
def test_linear_creep_compensator_process_equals_step(split):
    model = KelvinVoigtCreep(0.99, [0.03, 0.02, 0.05], [0.2, 10.0, 250.0], 1e-4)
    comp = LinearCreepCompensator.from_model(model)
    u = _walk(3000)
    stepped = np.array([comp.step(v) for v in u])
    state = comp.gcr.state
    comp.reset()
    blocks = np.concatenate([comp.process(u[k : k + split]) for k in range(0, u.size, split)])
    assert np.max(np.abs(blocks - stepped)) <= 1e-12 * np.max(np.abs(stepped))
    np.testing.assert_allclose(comp.gcr.state, state, rtol=1e-12)
    # and it still compensates: the model driven by the output gives the reference back
    model.reset()
    np.testing.assert_allclose(model.process(blocks), u, rtol=1e-12)


def test_short_and_long_inputs_agree_for_the_lfilter_blocks():
    """Blocks <= LFILTER_ABOVE samples take the matrix products, longer ones lfilter."""
    u = _walk(LFILTER_ABOVE + 500)
    for make in (
        lambda: KelvinVoigtCreep.log_law(0.04, 1e-4),
        lambda: ModalMechanics([500.0, 2000.0], [0.03, 0.1], [0.9, 0.1], 1e-4, 1.6e-4),
    ):
        long_run = make().process(u)
        block = make()
        short = np.concatenate([block.process(u[k : k + 100]) for k in range(0, u.size, 100)])
        assert np.max(np.abs(short - long_run)) <= 1e-12 * np.max(np.abs(long_run))
