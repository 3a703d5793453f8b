"""calibrate: from a connected (or simulated) actuator to a validated model in one
command (issue 24; docs/interfaces.md "calibrate").  No ROS import: the graph runs as
node processes (piezo_openloop.graph.launcher)."""
