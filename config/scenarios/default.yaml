# The short default scenario of `piezo-openloop run`: one 60 um step held 2 s
# (the bimorph preset's mid stroke), sampled at the run's rate.
/**/reference_generator:
  ros__parameters:
    scenario:
      type: step
      amplitude_m: 60.0e-6
      start_time_s: 0.1
      duration_s: 2.0
