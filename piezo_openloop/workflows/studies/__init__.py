"""Comparison studies run offline on the simulated plants (no ROS import)."""
