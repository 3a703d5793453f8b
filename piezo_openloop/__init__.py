"""piezo_openloop: sensorless precision positioning of piezoelectric actuators.

Layout (a map of the architecture):

- ``piezo_openloop.core``  compensators, models and metrics; numpy/scipy only, no ROS.
- ``piezo_openloop.plant`` the simulated actuator, driver electronics and sensor; no ROS.
- ``piezo_openloop.io``    bags (rosbags) and lab CSV; no rclpy.
- ``piezo_openloop.nodes`` thin rclpy adapters, one executable per node.
- ``piezo_openloop.cli``   the ``piezo-openloop`` user command.
"""

__version__ = "0.1.0"
