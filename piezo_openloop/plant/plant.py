"""The simulated actuator: electronics -> actuator (hysteresis, creep, dynamics,
temperature) -> sensor.  Input the commanded actuator voltage (V, the ``drive_voltage``
topic / the CSV ``voltage`` column), output the measured displacement (m).

Signal flow per sample ``k`` (period ``Ts``; internally ``substeps`` steps of
``dt = Ts / substeps`` with the DAC value held):

1. the driver software writes ``u / amplifier_gain`` to the DAC (clip to +-range,
   quantise); amplifier: gain, saturation, first-order bandwidth -> actuator voltage
   ``V`` (so ``V = u`` with ideal electronics);
2. ``bouc_wen`` / ``pi`` / ``linear``: free strain ``s = H[V]``, asymmetry
   ``s + c s^2``, creep ``s + creep[D]`` with drive ``D = s`` (``creep.drive: strain``) or
   ``k_v V`` (``voltage``), scaled by ``1 + creep_per_k dT``; mechanics (modes);
   ``phs``: effective voltage ``V + creep[V (1 + creep_per_k dT)]`` into the PHS model
   (its own mass dynamics), asymmetry on ``q``, optional extra modes;
3. true displacement ``y = gain_scale (1 + gain_per_k dT) y_act + offset_m_per_k dT``,
   ``dT = T - reference_c``;
4. sensor: offset, noise, quantisation, delay.

Timing convention: ``step(u_k)`` applies ``u_k`` from ``t_k = k Ts`` and returns the
measurement at the end of that hold interval, so a plant with every dynamic effect
disabled is memoryless (``y_k = f(u_k)``), and any lag or delay the diagnosis finds is
one that was configured.  ``temperature`` is the actuator temperature at ``t_k``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import Gain, StreamingBlock
from piezo_openloop.core.creep import KelvinVoigtCreep
from piezo_openloop.core.phs import PhsParameters
from piezo_openloop.plant.config import CREEP_DRIVES, HYSTERESIS_MODELS, merge_defaults
from piezo_openloop.plant.electronics import Amplifier, Dac
from piezo_openloop.plant.hysteresis import (
    BoucWenHysteresis,
    QuadraticMap,
    StaticPrandtlIshlinskii,
)
from piezo_openloop.plant.mechanics import ModalMechanics
from piezo_openloop.plant.phs import PortHamiltonianActuator
from piezo_openloop.plant.sensor import DisplacementSensor
from piezo_openloop.plant.thermal import ActuatorTemperature


class Plant(StreamingBlock):
    """Simulated piezo actuator with its driver and sensor (one channel).

    Build with :meth:`from_params` or :func:`~piezo_openloop.plant.load_plant`.

    Attributes after each ``step`` (or the last sample of ``process``):
        displacement: true tip displacement (m), before the sensor.
        voltage: actuator (amplifier output) voltage (V).
        temperature: actuator temperature (degC).
        time: ``t_k`` of the last processed sample (s).
    """

    def __init__(self, plant_cfg: Mapping[str, Any], sample_rate_hz: float, seed: int | None):
        if not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be > 0, got {sample_rate_hz!r}")
        cfg = merge_defaults(plant_cfg)
        self.cfg = cfg
        self.sample_rate_hz = float(sample_rate_hz)
        self.seed = seed
        n = cfg["substeps"]
        if n < 1:
            raise ValueError(f"plant.substeps must be >= 1, got {n!r}")
        self.substeps = n
        ts = 1.0 / self.sample_rate_hz
        dt = ts / n
        el, hy, cr, me, th, se = (
            cfg[k] for k in ("electronics", "hysteresis", "creep", "mechanics", "thermal", "sensor")
        )
        if not el["amplifier_gain"] > 0:
            raise ValueError(
                f"plant.electronics.amplifier_gain must be > 0, got {el['amplifier_gain']!r}"
            )
        self.dac = Dac(el["dac_bits"], el["dac_range_v"])
        self.amplifier = Amplifier(
            el["amplifier_gain"],
            dt,
            el["bandwidth_hz"],
            el["saturation_enabled"],
            el["output_min_v"],
            el["output_max_v"],
        )
        self._amp_gain = el["amplifier_gain"]
        tau = self.amplifier.time_constant_s
        model = hy["model"]
        if model not in HYSTERESIS_MODELS:
            raise ValueError(
                f"plant.hysteresis.model must be one of {HYSTERESIS_MODELS}, got {model!r}"
            )
        if not hy["enabled"]:
            model = "linear"
        self.model = model
        self.actuator: StreamingBlock
        if model == "bouc_wen":
            self.actuator = BoucWenHysteresis(**hy["bouc_wen"])
        elif model == "pi":
            self.actuator = StaticPrandtlIshlinskii(**hy["pi"])
        elif model == "phs":
            ph = dict(hy["phs"])
            refine = ph.pop("refine_levels")
            self.actuator = PortHamiltonianActuator(PhsParameters.from_params(ph), dt, tau, refine)
        else:
            self.actuator = Gain(hy["linear_gain_m_per_v"])
        self.asymmetry = (
            QuadraticMap(hy["output_quadratic_per_m"]) if hy["output_quadratic_per_m"] else None
        )
        self.creep: KelvinVoigtCreep | None = None
        if cr["enabled"]:
            if cr["drive"] not in CREEP_DRIVES:
                raise ValueError(
                    f"plant.creep.drive must be one of {CREEP_DRIVES}, got {cr['drive']!r}"
                )
            self.creep = KelvinVoigtCreep.log_law(
                cr["lambda_per_decade"],
                dt,
                cr["t0_s"],
                cr["tau_min_s"],
                cr["tau_max_s"],
                cr["n_elements"],
                cr["fit_t_max_s"],
            )
        # PHS creep is in volts (voltage drive, unit gain); others per configured drive.
        self._creep_from_strain = cr["drive"] == "strain" and model != "phs"
        self._creep_v_gain = 1.0 if model == "phs" else cr["voltage_gain_m_per_v"]
        self.mechanics = (
            ModalMechanics(
                me["natural_frequency_hz"], me["damping_ratio"], me["modal_gain"], dt, tau
            )
            if me["enabled"]
            else None
        )
        self.thermal = ActuatorTemperature(th, ts)
        self._tref = th["reference_c"]
        self._kg = th["gain_per_k"] if th["enabled"] else 0.0
        self._kc = th["creep_per_k"] if th["enabled"] else 0.0
        self._koff = th["offset_m_per_k"] if th["enabled"] else 0.0
        self._gain = cfg["gain_scale"]
        self.sensor = (
            DisplacementSensor(
                se["resolution_m"], se["noise_std_m"], se["delay_samples"], se["offset_m"], seed
            )
            if se["enabled"]
            else None
        )
        self.reset()

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_params(
        cls,
        params: Mapping[str, Any],
        seed: int | None = None,
        sample_rate_hz: float | None = None,
    ) -> Plant:
        """From a ``ros__parameters`` tree ``{sample_rate_hz, plant: {...}}``.

        ``sample_rate_hz`` (Hz) overrides the tree's value; ``seed`` seeds the sensor
        noise (None: fresh entropy).
        """
        if not isinstance(params, Mapping):
            raise ValueError("params must be a mapping with a 'plant' section")
        if "plant" not in params:
            raise ValueError("params has no 'plant' section")
        fs = sample_rate_hz if sample_rate_hz is not None else params.get("sample_rate_hz")
        if fs is None:
            raise ValueError("sample_rate_hz is missing (neither in params nor given)")
        if isinstance(fs, bool) or not isinstance(fs, (int, float)):
            raise ValueError(f"sample_rate_hz must be a number, got {fs!r}")
        return cls(params["plant"], float(fs), seed)

    def to_params(self) -> dict[str, Any]:
        """The full resolved tree (defaults filled in), as :meth:`from_params` reads it."""
        return {"sample_rate_hz": self.sample_rate_hz, "plant": copy.deepcopy(self.cfg)}

    # ----------------------------------------------------------------- streaming
    def reset(self) -> None:
        for block in (
            self.dac,
            self.amplifier,
            self.actuator,
            self.asymmetry,
            self.creep,
            self.mechanics,
            self.sensor,
        ):
            if block is not None:
                block.reset()
        self.thermal.reset()
        self._amp_step = self.amplifier.step
        self._act_step = self.actuator.step
        self._phs = self.model == "phs"
        self._k = 0
        self.displacement = 0.0
        self.voltage = 0.0
        self.temperature = self.thermal.value
        self.time = 0.0
        self._stepped_last = True

    def step(self, u: float) -> float:
        """One commanded actuator voltage (V) -> one measured displacement (m)."""
        k = self._k
        temp = self.thermal.sample(k)
        dtemp = temp - self._tref
        creep_scale = 1.0 + self._kc * dtemp
        dac = self.dac.step(float(u) / self._amp_gain)
        amp_step, act_step = self._amp_step, self._act_step
        asym, creep, mech = self.asymmetry, self.creep, self.mechanics
        v = y = 0.0
        for _ in range(self.substeps):
            v = amp_step(dac)
            if self._phs:
                ve = v + creep.step(v * creep_scale) if creep is not None else v
                y = act_step(ve)
                if asym is not None:
                    y = asym.step(y)
            else:
                y = act_step(v)
                if asym is not None:
                    y = asym.step(y)
                if creep is not None:
                    drive = y if self._creep_from_strain else self._creep_v_gain * v
                    y = y + creep.step(drive * creep_scale)
            if mech is not None:
                y = mech.step(y)
        y = self._gain * (1.0 + self._kg * dtemp) * y + self._koff * dtemp
        self.displacement = y
        self.voltage = v
        self.temperature = temp
        self.time = k / self.sample_rate_hz
        self._k = k + 1
        self._stepped_last = True
        return self.sensor.step(y) if self.sensor is not None else y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """Commanded actuator voltages (V) -> measured displacements (m), from the state.

        Vectorised for the linear parts (DAC, amplifier, creep, mechanics, sensor);
        the nonlinear hysteresis runs one lean loop.  Equal to repeated :meth:`step`.
        """
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        n_samples = x.size
        if n_samples == 0:
            return x.copy()
        n = self.substeps
        k0 = self._k
        fixed = self.thermal.constant_value()
        temp = self.thermal.samples(k0, n_samples)
        # a constant temperature stays a scalar: the same operations as step's
        dtemp = temp - self._tref if fixed is None else fixed - self._tref
        creep_scale = 1.0 + self._kc * dtemp
        if n > 1 and fixed is None:
            creep_scale = np.repeat(creep_scale, n)
        dac = self.dac.process(x / self._amp_gain)
        v = self.amplifier.process(np.repeat(dac, n) if n > 1 else dac)
        if self.model == "phs":
            ve = v + self.creep.process(v * creep_scale) if self.creep is not None else v
            y = self.actuator.process(ve)
            if self.asymmetry is not None:
                y = self.asymmetry.process(y)
        else:
            s = self.actuator.process(v)
            if self.asymmetry is not None:
                s = self.asymmetry.process(s)
            if self.creep is not None:
                drive = s if self._creep_from_strain else self._creep_v_gain * v
                s = s + self.creep.process(drive * creep_scale)
            y = s
        if self.mechanics is not None:
            y = self.mechanics.process(y)
        if n > 1:
            y = y[n - 1 :: n]
            v = v[n - 1 :: n]
        y = self._gain * (1.0 + self._kg * dtemp) * y + self._koff * dtemp
        self._last_true, self._last_voltage, self._last_temperature = y, v, temp
        self._stepped_last = False
        self.displacement = float(y[-1])
        self.voltage = float(v[-1])
        self.temperature = float(temp[-1])
        self.time = (k0 + n_samples - 1) / self.sample_rate_hz
        self._k = k0 + n_samples
        return self.sensor.process(y) if self.sensor is not None else y

    def temperature_at(self, index: int) -> float:
        """Actuator temperature (degC) of sample ``index`` of the last :meth:`process`
        call (after a :meth:`step`: that sample's, ``index`` 0)."""
        temps = getattr(self, "_last_temperature", None)
        if self._stepped_last or temps is None:
            return float(self.temperature)
        return float(temps[index])

    def simulate(self, u: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """Batch run that also returns the internal signals, one value per sample.

        Returns ``{"time" s, "dac" V (DAC output), "voltage" V (actuator), "displacement" m,
        "measured" m, "temperature" degC}``.  Uses the same code path as :meth:`process`.
        """
        x = np.asarray(u, dtype=float)
        k0 = self._k
        disp = np.empty(x.size)
        volt = np.empty(x.size)
        temp = np.empty(x.size)
        meas = np.empty(x.size)
        # chunked so memory stays bounded on long holds
        chunk = 65536
        for i in range(0, x.size, chunk):
            part = x[i : i + chunk]
            meas[i : i + part.size] = self.process(part)
            disp[i : i + part.size] = self._last_true
            volt[i : i + part.size] = self._last_voltage
            temp[i : i + part.size] = self._last_temperature
        return {
            "time": (k0 + np.arange(x.size)) / self.sample_rate_hz,
            "dac": self.dac.process(x / self._amp_gain),
            "voltage": volt,
            "displacement": disp,
            "measured": meas,
            "temperature": temp,
        }
