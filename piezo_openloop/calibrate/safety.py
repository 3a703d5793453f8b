"""The check drive's verdict (no ROS import): does the sensor answer the actuator, with
the right sign, without saturating?  Each failure is one CommandError line naming it.

On the check record (drive v in V, displacement y in m, rest and hold windows from
:func:`piezo_openloop.calibrate.drives.check_drive`):

- no displacement sample at all: nobody publishes the sensor topic;
- response dy = median(y, hold) - median(y, rest) below ``RESPONSE_NOISE_FACTOR`` times
  the rest's noise (and below ``MIN_RESPONSE_SHARE`` of |y| there): no response;
- dy of the sign opposite to the drive's step: wrong sign (a reference is displacement
  that grows with the voltage, docs/models.md s.1);
- y moving from the ramp's middle (40 to 60 % of the step) to the hold less than
  ``SATURATION_RATIO`` times it moved from rest to that middle, or y pinned at one
  value over the hold: the sensor saturates.
"""

from __future__ import annotations

import numpy as np

from piezo_openloop.errors import CommandError

RESPONSE_NOISE_FACTOR = 8.0
MIN_RESPONSE_SHARE = 1e-3
SATURATION_RATIO = 0.25


def check_response(
    v: np.ndarray, y: np.ndarray | None, rest: slice, hold: slice, topic: str
) -> float:
    """The check record's verdict (module docstring); returns the response's gain
    dy / dv (m/V) when the sensor passes."""
    if y is None or not np.any(np.isfinite(y)):
        raise CommandError(
            f"check drive: no sample on {topic}: nobody publishes the sensor topic (the "
            "actuator moved no further than the check step); start the sensor driver, or "
            "remap it onto that topic"
        )
    v = np.asarray(v, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    y_rest, y_hold = y[rest][ok[rest]], y[hold][ok[hold]]
    if y_rest.size < 2 or y_hold.size < 2:
        raise CommandError(
            f"check drive: {topic} lost most samples (rest {y_rest.size}, hold {y_hold.size}); "
            "check the sensor driver and input_qos"
        )
    dv = float(np.median(v[hold]) - np.median(v[rest]))
    dy = float(np.median(y_hold) - np.median(y_rest))
    noise = float(np.std(y_rest))
    floor = max(RESPONSE_NOISE_FACTOR * noise, MIN_RESPONSE_SHARE * abs(float(np.median(y_rest))))
    if abs(dy) <= floor or dy == 0.0:
        raise CommandError(
            f"check drive: the sensor does not respond: {topic} moved {dy * 1e6:.3g} um for "
            f"a {dv:+.3g} V step (rest noise {noise * 1e6:.3g} um); check the wiring, the "
            "amplifier and that the sensor measures this actuator"
        )
    if dy * dv < 0:
        raise CommandError(
            f"check drive: the sensor responds with the wrong sign: {topic} moved "
            f"{dy * 1e6:+.3g} um for a {dv:+.3g} V step; the displacement must grow with the "
            "drive voltage (flip the sensor's sign in its driver)"
        )
    ramp = np.arange(rest.stop, hold.start)
    ramp = ramp[ok[ramp]]
    if ramp.size >= 4:
        frac = (v[ramp] - np.median(v[rest])) / dv
        half = ramp[(frac >= 0.4) & (frac <= 0.6)]
        if half.size:
            first = float(np.median(y[half]) - np.median(y_rest))
            second = float(np.median(y_hold) - np.median(y[half]))
            pinned = np.ptp(y_hold) == 0 and noise > 0
            if (first * dy > 0 and second < SATURATION_RATIO * first * np.sign(dy)) or pinned:
                raise CommandError(
                    f"check drive: the sensor saturates: {topic} stops following the "
                    f"drive at {np.max(np.abs(y_hold)) * 1e6:.4g} um (the ramp's second half "
                    f"moved it {second * 1e6:.3g} um, the first {first * 1e6:.3g} um); check "
                    "the sensor's range and gain"
                )
    return dy / dv


__all__ = ["check_response"]
