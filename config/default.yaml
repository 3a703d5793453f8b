# Default run configuration: the simulated bimorph actuator of the bimorph paper
# (config/plants/bimorph.yaml), 1 kHz, one channel.  A standard ROS 2 params file:
# the nodes read it with --params-file, the offline tools with the same loader.
/**:
  ros__parameters:
    channels: [tip]
    sample_rate_hz: 1000.0
