"""The simulated actuator (stand-in for hardware): driver electronics, actuator
(hysteresis, creep, mechanics, temperature) and sensor.  numpy/scipy only, no ROS.

Entry points: :class:`Plant` (``Plant.from_params(params, seed)``, ``step``/``process``)
and :func:`load_plant` (preset name such as ``"bimorph"`` or a params file path).
"""

from piezo_openloop.plant.electronics import Amplifier, Dac
from piezo_openloop.plant.hysteresis import (
    BoucWenHysteresis,
    QuadraticMap,
    StaticPrandtlIshlinskii,
    bouc_wen_update,
)
from piezo_openloop.plant.mechanics import (
    ModalMechanics,
    modal_parameters_from_mass_spring_damper,
)
from piezo_openloop.plant.phs import PortHamiltonianActuator
from piezo_openloop.plant.plant import Plant
from piezo_openloop.plant.presets import load_plant, preset_names, preset_path
from piezo_openloop.plant.sensor import DisplacementSensor
from piezo_openloop.plant.thermal import ActuatorTemperature

__all__ = [
    "ActuatorTemperature",
    "Amplifier",
    "BoucWenHysteresis",
    "Dac",
    "DisplacementSensor",
    "ModalMechanics",
    "Plant",
    "PortHamiltonianActuator",
    "QuadraticMap",
    "StaticPrandtlIshlinskii",
    "bouc_wen_update",
    "load_plant",
    "modal_parameters_from_mass_spring_damper",
    "preset_names",
    "preset_path",
]
