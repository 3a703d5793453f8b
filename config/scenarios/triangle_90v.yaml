# Bimorph paper hysteresis experiment: unipolar triangle, 10 s period (0.1 Hz), peak
# 120 um (about 90 V on the bimorph preset), one period.
/piezo/reference_generator:
  ros__parameters:
    scenario:
      type: triangle
      amplitude_m: 120.0e-6
      frequency_hz: 0.1
      start_time_s: 0.0
      duration_s: 10.0
