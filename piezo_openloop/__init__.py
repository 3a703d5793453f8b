"""piezo_openloop: sensorless precision positioning of piezoelectric actuators.

Layout (a map of the architecture, lowest layer first; each package imports only from
those before it, checked by test/test_layers.py):

- ``piezo_openloop.errors``    every error type (UserError: one line, exit status 2).
- ``piezo_openloop.signals``   the signal table: topic, message type, field, unit.
- ``piezo_openloop.core``      compensators, models and metrics; numpy/scipy only, no ROS.
- ``piezo_openloop.params``    ROS 2 params files, the parameter schema, package:// files.
- ``piezo_openloop.registry``  the node registry: every node, its topics, schema, graphs.
- ``piezo_openloop.plant``     the simulated actuator, driver electronics and sensor.
- ``piezo_openloop.io``        bags (rosbags) and lab CSV; no rclpy.
- ``piezo_openloop.graph``     one run: the chain's blocks, the resolved configuration,
  the offline simulation and the launcher of the node processes; no rclpy.
- ``piezo_openloop.identify``  model identification from records.
- ``piezo_openloop.diagnose``  where simulation and measurement disagree, and why.
- ``piezo_openloop.compare``   figures of runs beside a baseline.
- ``piezo_openloop.workflows`` the papers' experiments, the demo, the results report.
- ``piezo_openloop.nodes``     thin rclpy adapters, one executable per node.
- ``piezo_openloop.cli``       the ``piezo-openloop`` user command.
- ``piezo_openloop.testing``   the pytest plugin: fixtures for integration tests of a stack.

The models are written out in docs/models.md, the interfaces in docs/interfaces.md.
"""

__version__ = "0.1.0"
