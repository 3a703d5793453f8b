"""The share of drive samples at the driver's limits, printed by ``run``, ``simulate``
and ``feedforward`` (a warning on stderr when it is not zero)."""

from __future__ import annotations

import sys


def report_saturation(voltage, driver: dict) -> dict[str, float]:
    """Print the share of drive samples at each driver limit, and warn on stderr."""
    shares = saturation(voltage, driver)
    print_saturation(shares, driver)
    return shares


def saturation(voltage, driver: dict) -> dict[str, float]:
    from piezo_openloop.core.metrics import saturation_shares

    return saturation_shares(voltage, float(driver["limits.v_min"]), float(driver["limits.v_max"]))


def print_saturation(shares: dict[str, float], driver: dict) -> None:
    from piezo_openloop.core.metrics import saturation_warning

    lo, hi = float(driver["limits.v_min"]), float(driver["limits.v_max"])
    print(
        f"at driver limits: {100 * shares['v_min']:.3g} % at v_min {lo:g} V, "
        f"{100 * shares['v_max']:.3g} % at v_max {hi:g} V"
    )
    warning = saturation_warning(shares, lo, hi)
    if warning:
        print(warning, file=sys.stderr)
