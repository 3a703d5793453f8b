# Bimorph paper hysteresis experiment: unipolar triangle 0..30 V (40 um through the
# bypass gain 120 um / 90 V), 10 s period (0.1 Hz), 1 kHz sampling, two periods.
/**/reference_generator:
  ros__parameters:
    scenario: {type: triangle, amplitude_m: 40.0e-6, frequency_hz: 0.1, start_time_s: 0.0, duration_s: 20.0}
