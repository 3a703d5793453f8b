"""Node processes import only what their block needs (core/__init__.py, io/__init__.py):
each of a graph's node processes would otherwise spend about 1.5 s of CPU importing
scipy.signal and scipy.stats, and 0.15 s importing rosbags, a third of a graph run's CPU.
Checked in a fresh interpreter per node, which imports the node's module and builds and
runs its blocks the way the node does (the default configuration; sample by sample and
a block of 100 samples)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from piezo_openloop.registry import executables

# What no node process may import.  scipy.optimize only where the block needs it: none
# now; the plant's creep model is fitted when it is built, by numpy's NNLS
# (core/nnls.py), and discretised by numpy's expm (plant/discretise.py), not
# scipy.linalg: about 0.9 s of CPU less at its start.  The Bouc-Wen inverse (the default
# hysteresis_inverse) finds its roots itself, jumps included (the probe's last block
# starts with one): about 0.6 s of CPU less at its start.
NEVER = (
    "scipy.signal",
    "scipy.stats",
    "scipy.interpolate",
    "scipy.integrate",
    "scipy.linalg",
    "matplotlib",
)
NEEDS_OPTIMIZE: tuple[str, ...] = ()
# rosbags (piezo_openloop.io.bag, .runinfo) only in the recorder, and where B > 1 (the
# block layout is checked against the rosbags type store).
NEEDS_ROSBAGS = ("recorder",)

PROBE = r"""
import importlib, json, sys
import numpy as np
from piezo_openloop.graph import chain
from piezo_openloop.graph.runconfig import resolve_run

name = sys.argv[1]
importlib.import_module(sys.argv[2])
graph = "closed_loop" if name == "pi_controller" else None
params = resolve_run("default", "staircase", graph=graph)[name]
if name in chain.BUILDERS:
    blocks = [chain.BUILDERS[name](params, i) for i in range(len(params["channels"]))]
elif name == "plant_simulator":
    blocks = [chain.build_plant(params, i) for i in range(len(params["channels"]))]
elif name == "actuator_driver":
    blocks = [chain.build_driver(params)]
elif name == "pi_controller":
    from piezo_openloop.graph.closed_loop import build_pi_controller
    pi = build_pi_controller(params)
    for k in range(200):
        pi.step(1e-5, 1e-6 * k)
    blocks = []
else:
    blocks = []
x = 2e-5 * np.sin(np.linspace(0.0, 6.0, 100)) + 3e-5
for block in blocks:
    block.process(np.zeros(2))
    block.reset()
    for v in x:
        block.step(float(v))
    block.process(x)
print(json.dumps(sorted(sys.modules)))
"""


@pytest.mark.parametrize("name", sorted(executables()))
def test_a_node_process_imports_neither_scipy_signal_nor_rosbags(name):
    module = executables()[name].split(":")[0]
    out = subprocess.run(
        [sys.executable, "-c", PROBE, name, module],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    loaded = set(json.loads(out))
    forbidden = NEVER + (() if name in NEEDS_OPTIMIZE else ("scipy.optimize",))
    forbidden += () if name in NEEDS_ROSBAGS else ("rosbags",)
    found = sorted(m for m in forbidden if m in loaded)
    assert not found, f"{name} ({module}) imports {found}"
    assert "rclpy" in loaded and "numpy" in loaded  # the probe did import the node


def test_every_name_piezo_openloop_io_exports_is_there():
    """piezo_openloop.io loads its names on first use: each one in __all__ resolves."""
    import piezo_openloop.io as io

    for name in io.__all__:
        assert getattr(io, name) is not None, name
    assert set(io.__all__) <= set(dir(io))
    with pytest.raises(AttributeError, match="no_such_name"):
        io.no_such_name  # noqa: B018
