# Identification record for a compensator that drives below 0 V: the bimorph paper's
# 90 V triangle (0 -> 90 V in 5 s -> 0) continued to -15 V, then back to 0 V at the
# rising rate (through the bypass gain 120 um / 90 V: 0 -> 120.0e-6 m -> -20.0e-6 m -> 0).
# Record it open loop (--bypass input_shaper,creep_compensator,hysteresis_inverse); the
# driver floor is the bimorph amplifier's -30 V.  Used with the 0..peak triangles, one
# record each, from rest.
/**/reference_generator:
  ros__parameters:
    scenario:
      type: piecewise_linear
      times_s: [0.0, 5.0, 10.0, 10.8333]
      levels_m: [0.0, 120.0e-6, -20.0e-6, 0.0]
      start_time_s: 0.0
      duration_s: 10.8333
/**/actuator_driver:
  ros__parameters:
    limits: {v_min: -30.0}
