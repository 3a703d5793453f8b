# Compensator models for the 'cantilever' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 5.65404e-07 m/V (0.5654 um/V)
#   hysteresis: fit 98.83 %  from run 1, run 2, run 3
#     model pi, 11 operators
#     mean |error| (um) per operator count: 1: 3.01, 2: 0.841, 3: 0.44, 4: 0.34, 5: 0.305, 6: 0.28, 7: 0.273, 8: 0.264, 9: 0.257, 10: 0.247, 11: 0.239, 12: 0.234
#     model error -0.507 .. 0.22 um
#   creep: fit 97.57 %  from run 4
#     linear creep: a = 0.9952 m/m, tau = 1.26, 14.7, 148 s
#     static gain of (hysteresis inverse + actuator): 1.316 m/m
#     measured drift 4.99 um over 300 s hold
#   dynamics: fit 69.70 %  from run 5
#     mode 462.28 Hz (wn 2904.6 rad/s), zeta 0.07387; shaper zvd
#     gain 0.9688 m/m, measured overshoot 44.5 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 98.83333646449253
# fit_percent.creep: 97.56574894256988
# fit_percent.dynamics: 69.69537135795412
/**:
  ros__parameters:
    hysteresis:
      type: pi
      thresholds:
      - 0.0
      - 5.328000000000003
      - 10.385999999999996
      - 15.210000000000003
      - 19.854000000000003
      - 24.348
      - 28.728000000000005
      - 36.552
      - 45.58800000000001
      - 54.40800000000001
      - 67.824
      weights:
      - 3.5975902293461577e-07
      - 3.699828586186674e-08
      - 4.800899547184215e-08
      - 4.8541578375960805e-08
      - 3.082813679829804e-08
      - 2.20018214501895e-08
      - 1.2500086790048765e-08
      - 1.0931747773788945e-08
      - 2.175852796770144e-09
      - 3.588349846071179e-09
      - 1.3541555729962903e-08
      offset: 5.095044429391947e-07
      initial_state:
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
    creep:
      type: linear
      static_gain: 0.9951662713327317
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.1156310843139135
        - 0.08829893231911834
        - 0.11665171053142115
        time_constants:
        - 1.2614253217778026
        - 14.657700473511749
        - 148.24887462494743
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 2904.598642642426
      zeta: 0.07387210529031328
    static_gain_m_per_v: 5.654035909493987e-07
