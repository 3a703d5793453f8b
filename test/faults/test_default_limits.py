"""Issue 15 item 4: the default driver limits refuse sustained full-range alternation
near each preset's mode (and at the Nyquist rate), while the steps the chain shapes
itself pass untouched; switching the protection off is warned about."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.shaping import InputShaper, zvd_shaper
from piezo_openloop.graph.chain import build_driver, build_plant
from piezo_openloop.graph.preflight import protection_warnings
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.params.files import load_params
from piezo_openloop.plant.presets import preset_path
from piezo_openloop.registry import validate

PRESETS = ["bimorph", "cantilever", "thesis_bw", "thesis_phs"]


def preset(name):
    tree = load_params(preset_path(name))
    mech = tree["plant"].get("mechanics", {})
    f_mode = (mech.get("natural_frequency_hz") or [500.0])[0]
    zeta = (mech.get("damping_ratio") or [0.02])[0]
    return float(tree["sample_rate_hz"]), float(f_mode), float(zeta)


def default_driver(fs):
    return build_driver(validate("actuator_driver", {"sample_rate_hz": fs}))


def square(f, fs, n, amplitude=1e308):
    k = np.arange(n)
    return np.where(np.floor(2.0 * f * k / fs) % 2 == 0, amplitude, -amplitude)


@pytest.mark.parametrize("name", PRESETS)
def test_full_range_alternation_near_the_mode_is_refused(name):
    fs, f_mode, _ = preset(name)
    lim = default_driver(fs).limits
    for f in (fs / 2.0, f_mode, 0.5 * f_mode):
        d = default_driver(fs)
        out = d.process(square(f, fs, int(0.5 * fs)))
        settled = out[int(0.02 * fs) :]  # after the first swings (20 ms)
        assert d.guard_trips >= 1
        assert np.ptp(settled) < 2.0 * lim.max_amplitude_v, (name, f)


def test_bimorph_tip_stays_within_its_stroke_under_the_square_wave():
    run = resolve_run("default", "default")
    fs = run["actuator_driver"]["sample_rate_hz"]
    drive = default_driver(fs).process(square(500.0, fs, 1000))
    tip = build_plant(run["plant_simulator"]).simulate(drive)["measured"]
    # the first two swings pass before the guard knows the frequency: about one unshaped
    # full-range step (measured 210 um against the step's 184 um); afterwards within the
    # 120 um stroke (0.9 mm without the guard)
    step = build_plant(run["plant_simulator"]).simulate(np.full(1000, 90.0))["measured"]
    assert np.max(np.abs(tip)) <= 1.25 * np.max(np.abs(step))
    assert np.max(np.abs(tip[int(0.05 * fs) :])) < 125e-6


@pytest.mark.parametrize("name", PRESETS)
def test_shaped_full_range_steps_pass_the_guard(name):
    fs, f_mode, zeta = preset(name)
    d = default_driver(fs)
    wn = 2 * np.pi * f_mode
    amplitudes, times = zvd_shaper(wn, zeta)
    shaper = InputShaper(amplitudes, times, 1.0 / fs, wn=wn, zeta=zeta)
    n = int(0.2 * fs)
    v = np.zeros(4 * n)
    v[n : 2 * n], v[2 * n : 3 * n], v[3 * n :] = 90.0, 10.0, 80.0  # up, down, up
    d.process(shaper.process(v))
    assert d.guard_trips == 0 and d.guard_count == 0


@pytest.mark.parametrize("scenario", ["default", "staircase"])
def test_the_chains_own_runs_pass_the_default_guard(scenario):
    run = resolve_run("default", scenario)
    data = simulate_run(run)
    d = build_driver(run["actuator_driver"])
    d.process(data.voltage_command)
    assert d.guard_trips == 0 and d.guard_count == 0
    assert protection_warnings(run) == []


def test_protection_switched_off_is_warned_about():
    off = {"watchdog_timeout_s": 0.0, "limits": {"max_frequency_hz": 0.0, "v_max": 200.0}}
    text = " ".join(
        protection_warnings(resolve_run("default", "default", {"actuator_driver": off}))
    )
    assert "watchdog_timeout_s = 0" in text and "frequency guard is off" in text
    assert "200 V is beyond the 'bimorph' amplifier's 150 V" in text
