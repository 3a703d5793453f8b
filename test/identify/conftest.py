"""Synthetic measured runs shared by the identification tests (built once per module)."""

from __future__ import annotations

import pytest
from identify_synthetic import measured_run, step_voltage, triangles

from piezo_openloop.identify import identify_model


@pytest.fixture(scope="session")
def tri_run():
    """0.1 Hz triangles of 30, 60, 90 V peak, 1 kHz (bimorph paper s.2)."""
    _, v = triangles((30.0, 60.0, 90.0), 10.0, 1000.0)
    return measured_run(v, 1000.0, seed=1, source="tri.csv")


@pytest.fixture(scope="session")
def creep_run():
    """30 V step held 1200 s, sampled at 20 Hz (coarse, to keep the tests fast)."""
    return measured_run(step_voltage(30.0, 1201.0, 20.0, 1.0), 20.0, seed=2, source="hold.csv")


@pytest.fixture(scope="session")
def step_run():
    """30 V step at 5 kHz, 0.4 s."""
    return measured_run(step_voltage(30.0, 0.4, 5000.0, 0.05), 5000.0, seed=3, source="step.csv")


@pytest.fixture(scope="session")
def model(tri_run, creep_run, step_run):
    """All three parts from unlabelled runs, default options."""
    return identify_model([(None, tri_run), (None, creep_run), (None, step_run)])
