# A staircase of 20, 60, 100, 40 um, 1 s per level: steps up and down.
/**/reference_generator:
  ros__parameters:
    scenario:
      type: staircase
      levels_m: [20.0e-6, 60.0e-6, 100.0e-6, 40.0e-6]
      dwell_s: 1.0
      start_time_s: 0.1
      duration_s: 4.1
