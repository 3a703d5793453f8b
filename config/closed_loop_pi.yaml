# Closed-loop PI baseline of the thesis (seed 001, ch. 3-4): the pi_controller node
# replaces the open-loop chain; reference + displacement -> voltage_command ->
# actuator_driver -> drive_voltage -> plant.  Thesis set-up: PB4VB2S on the PHS preset,
# 10 kHz, +-150 V drive (the thesis's 150 V saturation block; the preset's amplifier
# saturates at +-150 V), no slew limit (A400DI: DC to MHz).  The lower limit is -150 V,
# not 0: after an excursion the PHS bender rests ~11 um above zero at 0 V (hysteron
# charge and creep), and only a negative voltage brings it back to a 0 um reference.
# Gains: thesis design 2 (eq. 3.16, step-identified model), the one that did not
# oscillate on the real plant.  Design 1 (eq. 3.14): kp 8.5811e5, ki 9.6755e8.
# Feedforward (eq. 3.28, used by the thesis with design 2 on sines): 530737.0 V/m.
/**/pi_controller:
  ros__parameters:
    kp: 2.3164e+4
    ki: 1.8384e+8
    feedforward_gain: 0.0
    u_min: -150.0
    u_max: 150.0
    anti_windup: true
    pairing: lockstep
    initial_measurement_m: 0.0
/**/actuator_driver:
  ros__parameters:
    limits:
      v_min: -150.0
      v_max: 150.0
      slew_rate_v_per_s: 1.0e+8  # 1e4 V per sample: out of the way, as in the thesis
      # No frequency guard, as in the thesis: the PI's own step transient rings above
      # 100 Hz at more than 20 V, and holding its centre would open the loop.
      max_frequency_hz: 0.0
      max_amplitude_v: 0.0
/**/plant_simulator:
  ros__parameters:
    preset: thesis_phs
/**/reference_generator:
  ros__parameters:
    pacing: lockstep
    graph: closed_loop  # wait for pi_controller, not the three stages (also under ros2 run)
    scenario:
      type: step
      amplitude_m: 70.0e-6
      start_time_s: 0.01
      duration_s: 0.2
# Last, so that a -p NAME:=VALUE after --params-file wins over it (rcl adds -p to
# the /** entry, and applies the entries in the order they first appear).
/**:
  ros__parameters:
    channels: [tip]
    sample_rate_hz: 10000.0
