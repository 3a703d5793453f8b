# Bimorph paper rate-dependence experiment: a sine of 30 V amplitude about 30 V
# (0..60 V, i.e. 0..80 um through the bypass gain 120 um / 90 V) at 0.1 Hz.
/**/reference_generator:
  ros__parameters:
    scenario: {type: sine, amplitude_m: 80.0e-6, frequency_hz: 0.1, start_time_s: 0.0, duration_s: 30.0}
