# Bimorph paper hysteresis experiment: unipolar triangle 0..60 V (80 um), 0.1 Hz, two periods.
/**/reference_generator:
  ros__parameters:
    scenario: {type: triangle, amplitude_m: 80.0e-6, frequency_hz: 0.1, start_time_s: 0.0, duration_s: 20.0}
