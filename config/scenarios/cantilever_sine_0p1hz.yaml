# Cantilever paper hysteresis experiment: a 0.1 Hz sine, 0..20 um (40 V), on the
# cantilever preset with its shipped model (config/models/cantilever.yaml) and the
# bypass gain of its nominal 20 um / 40 V (what every stage bypassed divides by).
/**/reference_generator:
  ros__parameters:
    scenario: {type: sine, amplitude_m: 20.0e-6, frequency_hz: 0.1, start_time_s: 0.0, duration_s: 20.0}
/**/plant_simulator:
  ros__parameters:
    preset: cantilever
/**/input_shaper:
  ros__parameters:
    model_file: package://piezo_openloop/config/models/cantilever.yaml
/**/creep_compensator:
  ros__parameters:
    model_file: package://piezo_openloop/config/models/cantilever.yaml
/**/hysteresis_inverse:
  ros__parameters:
    model_file: package://piezo_openloop/config/models/cantilever.yaml
    static_gain_m_per_v: 5.0e-7
