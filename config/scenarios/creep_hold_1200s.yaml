# Bimorph paper creep experiment: a 30 V step (40 um) held 1200 s at 1 kHz.  Long: run
# it with lockstep pacing (the default here), which goes faster than real time.
/**/reference_generator:
  ros__parameters:
    pacing: lockstep
    window: 100
    completion_timeout_s: 120.0
    scenario: {type: step, amplitude_m: 40.0e-6, start_time_s: 1.0, duration_s: 1201.0}
