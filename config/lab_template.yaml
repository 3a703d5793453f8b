# Lab configuration template (issue 24): copy it to LAB.yaml and set every value marked
# LAB to your hardware.  A standard ROS 2 params file: the nodes read it with
# --params-file, and every piezo-openloop command with --config LAB.yaml (plan,
# feedforward, run, simulate).  Every field a lab must set is here
# (params/schema.py: LAB_PARAMETERS; test/test_lab_template.py checks it); the rest keeps
# its default (docs/interfaces.md "Node parameters").  Units are SI: V, V/s, Hz, s, m.
#
# The graph (README "From an actuator to compensated runs"):
#   reference_generator -> input_shaper -> creep_compensator -> hysteresis_inverse
#     -> actuator_driver --drive_voltage--> YOUR amplifier node -> actuator
#     YOUR sensor node --displacement--> reference_generator, recorder
#
# Namespace.  Sections are keyed /**/<node>, so this file applies in any namespace.  The
# graph's namespace is /piezo unless you start the nodes in another one:
#   ros2 run piezo_openloop <node> --ros-args -r __ns:=/lab --params-file LAB.yaml
#   ros2 launch piezo_openloop openloop.launch.py namespace:=/lab config:=LAB.yaml  (a dry
#     run: the launch file starts plant_simulator too, so not with your sensor node)
#   PIEZO_NAMESPACE=/lab python -m piezo_openloop.nodes <node> --ros-args --params-file LAB.yaml
#
# Topics of your own nodes (docs/interfaces.md "The DAQ path"): your amplifier node
# subscribes <ns>/drive_voltage (sensor_msgs/JointState, effort in V, one entry per
# channel); your sensor node publishes <ns>/displacement (sensor_msgs/JointState,
# position in m, positive where a rising voltage moves the actuator, header.stamp = the
# stamp of the drive sample it answers).  Give your nodes these names by a remap on
# YOUR node, e.g.
#   ros2 run my_lab sensor_node --ros-args -r position:=/piezo/displacement
#   ros2 run my_lab amplifier_node --ros-args -r command:=/piezo/drive_voltage
# not on this package's nodes: a remap on the recorder records the sensor's own name,
# which the offline tools (load_run) do not find.  No parameter names these topics.
/**/actuator_driver:
  ros__parameters:
    limits:
      v_min: 0.0            # LAB: lowest voltage your amplifier/DAQ may output (V)
      v_max: 10.0           # LAB: highest voltage (V); the plan covers v_min..v_max
      slew_rate_v_per_s: 1.0e4  # LAB: what the amplifier can follow (V/s); above it a
                            # shaped step no longer cancels the mode (README)
      max_frequency_hz: 100.0   # LAB: frequency guard: an oscillation above this (Hz) ...
      max_amplitude_v: 2.0      # LAB: ... and this amplitude (V) is held at its centre;
                            # both 0.0 = off (docs/models.md s.5)
      safe_voltage: 0.0     # LAB: the rest/safe voltage (V), in v_min..v_max; the
                            # watchdog ramps there and every run starts from it
    watchdog_timeout_s: 0.5 # LAB: no command for this long (wall time, s) -> ramp to
                            # safe_voltage at the slew limit; 0.0 = off (warned about)
    soft_start_s: 0.1       # LAB: from rest the drive moves at most the full range per
                            # soft_start_s until it reaches the chain's output (s);
                            # 0.0 = off (docs/models.md s.1 "Soft start")
/**/reference_generator:
  ros__parameters:
    pacing: realtime        # LAB: realtime on hardware (one sample per 1/fs);
                            # lockstep only on the simulator
    input_qos: reliable     # LAB: QoS of YOUR sensor's displacement publisher:
                            # reliable (the default QoS), sensor_data (best effort,
                            # samples may be lost) or lossless (this package's QoS)
    upstream_node: ""       # LAB: YOUR sensor node's full name (e.g. /lab/sensor_driver):
                            # the only node besides the graph's own whose displacement
                            # is taken; "" = the one publisher of displacement is taken
                            # as your sensor, a second one is refused (docs/interfaces.md
                            # "Foreign-publisher guard")
/**/recorder:
  ros__parameters:
    input_qos: reliable     # LAB: the same as reference_generator's
    upstream_node: ""       # LAB: the same as reference_generator's
/**/input_shaper:
  ros__parameters:
    enabled: false          # LAB: false until identified; then true and model_file
    model_file: ""          # LAB: the model written by identify (or calibrate)
/**/creep_compensator:
  ros__parameters:
    enabled: false          # LAB: as input_shaper
    model_file: ""          # LAB: as input_shaper
/**/hysteresis_inverse:
  ros__parameters:
    enabled: false          # LAB: as input_shaper
    model_file: ""          # LAB: as input_shaper
    static_gain_m_per_v: 1.0e-6  # LAB: your actuator's rough gain (m/V): the bypassed
                            # chain is V = y / static_gain (identify writes the fitted one)
# A dry run on the simulator instead of hardware: name a plant preset (config/plants/)
# here; on hardware the plant_simulator node is not started and this section is ignored.
/**/plant_simulator:
  ros__parameters:
    preset: bimorph
# Last, so that a -p NAME:=VALUE after --params-file wins over it (rcl adds -p to the
# /** entry, and applies the entries in the order they first appear).
/**:
  ros__parameters:
    channels: [tip]         # LAB: one name per actuator channel (JointState name order)
    sample_rate_hz: 1000.0  # LAB: the DAQ's sample rate (Hz), the same on every node
    # B = 1: sensor_msgs/JointState per sample, what a lab's own amplifier and sensor
    # nodes usually speak; B > 1: JointTrajectory blocks (0 = chosen from the rate, 10 ms
    # of samples: cheaper, but the lab's nodes must read and write blocks)
    samples_per_message: 1  # LAB: samples per message B (README "B")
