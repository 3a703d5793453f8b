# A 20 um step of both gripper fingers held 0.4 s (config/gripper_two_finger.yaml):
# inside the stroke of the bimorph (120 um at 90 V) and of the cantilever (about 50 um).
/**/reference_generator:
  ros__parameters:
    scenario:
      type: step
      amplitude_m: 20.0e-6
      start_time_s: 0.02
      duration_s: 0.4
