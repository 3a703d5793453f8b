"""SafeDriver: limits, slew, rejection, frequency guard, watchdog, under garbage input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezo_openloop.core.driver import DriverLimits, SafeDriver
from piezo_openloop.params.files import dump_params, load_params

TS = 1e-4  # 10 kHz


def limits(**kw):
    base = {"v_min": -20.0, "v_max": 150.0, "slew_rate_v_per_s": 2e5, "watchdog_timeout_s": 0.01}
    base.update(kw)
    return DriverLimits(**base)


def assert_safe_trace(v, lim, prev0):
    tol = 1e-9 * lim.slew_rate_v_per_s * TS
    assert np.all(np.isfinite(v))
    assert np.all(v >= lim.v_min) and np.all(v <= lim.v_max)
    dv = np.abs(np.diff(np.concatenate([[prev0], v])))
    assert np.all(dv <= lim.slew_rate_v_per_s * TS + tol)


def test_range_and_slew_limits_are_counted():
    d = SafeDriver(limits(), TS)
    out = d.process([1000.0] * 100)  # +20 V per sample at most
    assert out[0] == pytest.approx(20.0)
    assert out[-1] == 150.0
    assert d.range_count == 100 and d.slew_count == 7
    assert d.state == "running"
    assert d.step(-1e30) == pytest.approx(130.0)


def test_small_commands_pass_through_exactly():
    d = SafeDriver(limits(), TS)
    x = 5.0 * np.sin(2 * np.pi * 50 * TS * np.arange(1000))
    np.testing.assert_array_equal(d.process(x), x)
    assert d.counters() == dict.fromkeys(d.counters(), 0)


@pytest.mark.parametrize(
    "bad", [math.nan, math.inf, -math.inf, None, "12", object(), 10**400, -(10**400)]
)
def test_nonfinite_commands_go_to_the_safe_state(bad):
    """Issue 15: a command that is not a finite number is a fault: the driver ramps to
    safe_voltage at the slew limit at once (never holds), and resumes on the next good
    command."""
    lim = limits(safe_voltage=0.0, slew_rate_v_per_s=1e5)  # 10 V per sample
    d = SafeDriver(lim, TS)
    d.process(np.linspace(0.0, 40.0, 9))  # 5 V per sample: 40 V, running
    assert d.v_out == 40.0 and d.state == "running"
    assert d.step(bad) == 30.0
    assert d.rejected_count == 1 and d.state == "watchdog" and d.watchdog_count == 1
    out = [d.idle() for _ in range(5)]
    assert out == [20.0, 10.0, 0.0, 0.0, 0.0] and d.state == "safe"
    assert d.step(5.0) == 5.0 and d.state == "running"


@pytest.mark.parametrize("bad_t", [math.nan, math.inf, -math.inf, 10**400, None])
def test_nonfinite_time_goes_to_the_safe_state(bad_t):
    """A NaN (or infinite, or overflowing) time stamp can neither disable the watchdog nor
    raise: it is a fault like a NaN command."""
    lim = limits(safe_voltage=0.0, slew_rate_v_per_s=1e5, watchdog_timeout_s=0.01)
    d = SafeDriver(lim, TS)
    d.process(np.full(10, 30.0), 1.0 + TS * np.arange(10))
    assert d.v_out == 30.0
    if bad_t is None:  # a time the driver cannot use in idle()
        assert d.idle(math.nan) == 20.0
    else:
        assert d.step(30.0, bad_t) == 20.0
    assert d.state == "watchdog" and d.rejected_count == (0 if bad_t is None else 1)
    assert d.idle(bad_t if bad_t is not None else math.nan) == 10.0
    assert d.idle() == 0.0 and d.state == "safe"
    assert d.check_watchdog(math.nan)


def test_nan_time_of_an_accepted_command_cannot_stop_the_watchdog():
    lim = limits(safe_voltage=0.0, slew_rate_v_per_s=1e5, watchdog_timeout_s=0.01)
    d = SafeDriver(lim, TS)
    d.step(30.0, 1.0)
    d.step(30.0, math.nan)  # refused: the last accepted time stays 1.0
    d.step(30.0, 1.0 + TS)  # accepted again
    assert d.check_watchdog(1.0 + 1.0)  # 1 s of silence on a finite clock trips


def test_watchdog_ramps_to_safe_voltage_at_slew_limit():
    lim = limits(safe_voltage=5.0, slew_rate_v_per_s=1e4)  # 1 V per sample
    d = SafeDriver(lim, TS)
    d.process(np.linspace(5.0, 100.0, 200))
    assert d.state == "running"
    t_last = d.t
    assert not d.check_watchdog(t_last + 0.005)
    out = [d.idle() for _ in range(99)]  # silence: hold until the timeout
    assert np.all(np.array(out) == 100.0) and d.state == "running"
    out = np.array([d.idle() for _ in range(200)])
    assert d.watchdog_count == 1
    assert_safe_trace(out, lim, 100.0)
    k_safe = np.argmax(out == 5.0)
    assert np.all(np.diff(out[:k_safe]) == pytest.approx(-1.0))
    assert out[-1] == 5.0 and d.state == "safe"
    assert d.check_watchdog(d.t + 1.0)
    # a new command resumes, slew-limited
    assert d.step(50.0) == pytest.approx(6.0) and d.state == "running"


def test_garbage_stream_goes_to_the_safe_state():
    lim = limits(safe_voltage=0.0)  # 20 V per sample
    d = SafeDriver(lim, TS)
    d.process(np.full(50, 80.0))
    out = d.process(np.full(2000, np.nan))
    assert d.rejected_count == 2000 and d.watchdog_count == 1
    np.testing.assert_array_equal(out[:5], [60.0, 40.0, 20.0, 0.0, 0.0])
    assert out[-1] == 0.0 and d.state == "safe"
    assert d.idle() == 0.0 and d.state == "safe"


def sine(f, amp, n, offset=60.0):
    return offset + amp * np.sin(2 * np.pi * f * TS * np.arange(n))


def test_frequency_guard_trips_on_fast_large_oscillation():
    lim = limits(max_frequency_hz=150.0, max_amplitude_v=20.0, slew_rate_v_per_s=1e6)
    d = SafeDriver(lim, TS)
    d.process(np.full(10, 60.0))
    out = d.process(sine(300.0, 40.0, 2000))  # 300 Hz, 40 V amplitude: too fast and large
    assert d.guard_trips >= 1 and d.guard_count > 1500
    assert d.state == "frequency_guard"
    # held near the centre of the oscillation after the trip
    assert np.max(np.abs(out[500:] - 60.0)) < 1.0
    # after the hold time with a slow command, it follows again
    out2 = d.process(np.full(int(2 * lim.guard_hold_s / TS), 70.0))
    assert out2[-1] == 70.0 and d.state == "running"


@pytest.mark.parametrize("f, amp", [(100.0, 40.0), (600.0, 15.0)])
def test_frequency_guard_lets_slow_or_small_oscillations_through(f, amp):
    lim = limits(max_frequency_hz=150.0, max_amplitude_v=20.0, slew_rate_v_per_s=1e6)
    d = SafeDriver(lim, TS)
    x = sine(f, amp, 3000)
    d.v_out = x[0]
    np.testing.assert_array_equal(d.process(x), x)
    assert d.guard_trips == 0


def test_property_random_garbage_never_breaks_limits():
    rng = np.random.default_rng(12345)
    for trial in range(20):
        vmin, vmax = float(rng.uniform(-50, 0)), float(rng.uniform(10, 200))
        guard = trial % 2 == 0
        lim = DriverLimits(
            v_min=vmin,
            v_max=vmax,
            slew_rate_v_per_s=float(10 ** rng.uniform(3, 6)),
            max_frequency_hz=150.0 if guard else None,
            max_amplitude_v=10.0 if guard else None,
            safe_voltage=float(rng.uniform(vmin, vmax)),
            watchdog_timeout_s=float(rng.uniform(1e-3, 2e-2)),
        )
        d = SafeDriver(lim, TS)
        out = []
        for _ in range(30):  # segments of random kind
            n = int(rng.integers(1, 300))
            kind = rng.integers(0, 6)
            if kind == 0:
                seg = rng.choice([np.nan, np.inf, -np.inf], size=n)
            elif kind == 1:
                seg = rng.choice([1e30, -1e30, 1e300], size=n)
            elif kind == 2:
                seg = rng.uniform(-500, 500, size=n)
            elif kind == 3:
                seg = sine(float(rng.uniform(1, 2000)), float(rng.uniform(0, 100)), n)
            elif kind == 4:
                seg = None  # silence
            else:
                seg = np.where(rng.random(n) < 0.3, np.nan, rng.normal(50, 30, n))
            if seg is None:
                out.extend(d.idle() for _ in range(n))
            else:
                out.extend(d.process(seg))
            assert d.state in ("safe", "running", "frequency_guard", "watchdog")
        assert_safe_trace(np.array(out), lim, lim.safe_voltage)
        # finally: long silence reaches the safe voltage
        n_need = int((lim.v_max - lim.v_min) / (lim.slew_rate_v_per_s * TS)) + 2
        n_need += int(lim.watchdog_timeout_s / TS) + 2
        tail = np.array([d.idle() for _ in range(n_need)])
        assert_safe_trace(tail, lim, out[-1])
        assert tail[-1] == lim.safe_voltage and d.state == "safe"


def test_process_equals_step_with_times():
    lim = limits(max_frequency_hz=150.0, max_amplitude_v=20.0, slew_rate_v_per_s=3e5)
    rng = np.random.default_rng(3)
    x = np.concatenate([sine(400.0, 60.0, 500), rng.uniform(-100, 300, 500)])
    x[::37] = np.nan
    t = 100.0 + TS * np.arange(x.size)
    a, b = SafeDriver(lim, TS), SafeDriver.from_params(SafeDriver(lim, TS).to_params())
    stepped = np.array([a.step(xi, ti) for xi, ti in zip(x, t, strict=True)])
    batch = np.concatenate([b.process(x[:300], t[:300]), b.process(x[300:], t[300:])])
    np.testing.assert_array_equal(stepped, batch)
    assert a.counters() == b.counters()
    a.reset()
    assert a.v_out == lim.safe_voltage and a.state == "safe" and a.rejected_count == 0


@pytest.mark.parametrize("soft", [None, 0.005])
@pytest.mark.parametrize("guard", [True, False])
def test_process_equals_step_on_its_own_clock(guard, soft):
    """process() without times (the node's path, inlined) gives step()'s values, state,
    clock and counters: range, slew, guard, soft start again after rejected samples."""
    kw = {"max_frequency_hz": 150.0, "max_amplitude_v": 20.0} if guard else {}
    lim = limits(slew_rate_v_per_s=3e5, soft_start_s=soft, **kw)
    rng = np.random.default_rng(4)
    x = np.concatenate([sine(400.0, 60.0, 500), rng.uniform(-100, 300, 500), sine(50, 9, 300)])
    x[::37] = np.nan
    x[400:420] = np.inf
    a, b = SafeDriver(lim, TS), SafeDriver(lim, TS)
    stepped = np.array([a.step(xi) for xi in x])
    batch = np.concatenate([b.process(x[:301]), b.process(x[301:])])
    np.testing.assert_array_equal(stepped, batch)
    assert a.counters() == b.counters() and a.counters()["rejected"] > 0
    assert (a.state, a.t, a.last_input_t, a.v_out) == (b.state, b.t, b.last_input_t, b.v_out)
    if guard:
        assert a.guard_trips > 0
    if soft:
        assert a.soft_start_count > 0


def test_limits_params_round_trip_yaml(tmp_path):
    lim = limits(max_frequency_hz=150.0, max_amplitude_v=20.0)
    dump_params({"driver": lim.to_params()}, tmp_path / "d.yaml")
    back = DriverLimits.from_params(load_params(tmp_path / "d.yaml")["driver"])
    assert back == lim
    off = DriverLimits.from_params(limits().to_params())
    assert off.max_frequency_hz is None and not off.guard_enabled


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"v_min": 10.0, "v_max": 0.0}, "v_max"),
        ({"slew_rate_v_per_s": 0.0}, "slew_rate_v_per_s"),
        ({"safe_voltage": 500.0}, "safe_voltage"),
        ({"max_frequency_hz": 100.0}, "max_amplitude_v"),
        ({"watchdog_timeout_s": math.nan}, "watchdog_timeout_s"),
    ],
)
def test_bad_limits(kw, name):
    with pytest.raises(ValueError, match=name):
        limits(**kw)


def test_bad_driver_arguments():
    with pytest.raises(ValueError, match="sample_period"):
        SafeDriver(limits(), 0.0)
    with pytest.raises(ValueError, match="unknown"):
        DriverLimits.from_params({**limits().to_params(), "vmax": 1.0})


# ---------------------------------------------------------------- soft start
def test_soft_start_ramps_to_a_target_away_from_rest_then_only_slews():
    """A command far from rest is ramped to at the full range per soft_start_s; once the
    output has reached it, only the slew limit acts (a later jump is not softened)."""
    lim = limits(soft_start_s=0.01)  # 170 V in 10 ms: 1.7 V per sample at 10 kHz
    d = SafeDriver(lim, TS)
    sdv = (lim.v_max - lim.v_min) * TS / 0.01
    out = d.process([16.0] * 30)
    np.testing.assert_allclose(out[:9], sdv * np.arange(1, 10), rtol=1e-12)
    assert np.all(out[9:] == 16.0) and d.soft_start_count == 9
    assert d.step(100.0) == pytest.approx(36.0)  # joined: the slew limit, 20 V a sample
    assert d.slew_count == 1 and d.soft_start_count == 9


def test_soft_start_leaves_a_command_that_starts_at_rest_untouched():
    on, off = SafeDriver(limits(soft_start_s=0.1), TS), SafeDriver(limits(), TS)
    x = 60.0 * np.sin(2 * np.pi * 5.0 * TS * np.arange(4000)) ** 2  # from 0 V, 1.9 V/ms
    np.testing.assert_array_equal(on.process(x), off.process(x))
    assert on.soft_start_count == 0


def test_soft_start_again_after_a_fault_and_bounded_for_any_input():
    lim = limits(soft_start_s=0.005, slew_rate_v_per_s=1e6)
    d = SafeDriver(lim, TS)
    sdv = (lim.v_max - lim.v_min) * TS / 0.005  # 3.4 V per sample, below the slew's 100
    rng = np.random.default_rng(5)
    x = rng.uniform(-100.0, 300.0, 50)
    out = d.process(x)
    assert np.all(out >= lim.v_min) and np.all(out <= lim.v_max)
    assert abs(out[0]) <= sdv * (1 + 1e-12)  # from 0 V, not the command's jump
    d.process([np.nan] + [0.0] * 200)  # a fault: to the safe state, then commands at 0 V
    assert d.v_out == 0.0
    d.process([np.nan])
    while d.state != "safe":
        d.idle()
    assert d.step(120.0) == pytest.approx(sdv)  # from rest again: ramped


def test_the_end_ramp_reaches_the_safe_state_by_design_not_as_a_fault():
    """End of a run (docs/interfaces.md "End of stream"): from the last output to
    safe_voltage at the slew limit, in pieces of at most max_samples; no counter moves."""
    lim = limits(safe_voltage=10.0)
    d = SafeDriver(lim, TS)
    d.process([10.0 + 20.0 * k for k in range(1, 6)])  # up to 110 V, 20 V per sample
    before = d.counters()
    first = d.end_ramp(3)
    rest = d.end_ramp(100)
    ramp = np.concatenate([first, rest])
    assert len(first) == 3
    np.testing.assert_allclose(ramp, [90.0, 70.0, 50.0, 30.0, 10.0])
    assert_safe_trace(ramp, lim, 110.0)
    assert d.state == "safe" and d.end_ramp(100).size == 0
    assert d.counters() == before  # neither a watchdog trip nor a clamp
