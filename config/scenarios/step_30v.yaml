# Step response for the vibration model: 30 V (40 um) at t = 0.1 s, 1 s long.
/**/reference_generator:
  ros__parameters:
    scenario: {type: step, amplitude_m: 40.0e-6, start_time_s: 0.1, duration_s: 1.0}
