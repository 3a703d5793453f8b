# Cantilever paper hysteresis experiment: a 0.1 Hz sine, 0..20 um (40 V on the
# cantilever preset); use with --set plant_simulator:preset=cantilever and a matching
# static gain (hysteresis_inverse static_gain_m_per_v 0.5e-6).
/**/reference_generator:
  ros__parameters:
    scenario: {type: sine, amplitude_m: 20.0e-6, frequency_hz: 0.1, start_time_s: 0.0, duration_s: 20.0}
