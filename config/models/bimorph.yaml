# Compensator models for the 'bimorph' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 1.24576e-06 m/V (1.246 um/V)
#   hysteresis: fit 97.29 %  from run 1, run 2, run 3
#     model pi, 8 operators
#     mean |error| (um) per operator count: 
#     model error -2.09 .. 1.52 um
#   creep: fit 96.16 %  from run 4
#     linear creep: a = 0.998 m/m, tau = 1.33, 15.1, 151 s
#     static gain of (hysteresis inverse + actuator): 1.138 m/m
#     measured drift 4.32 um over 300 s hold
#   dynamics: fit 92.06 %  from run 5
#     mode 497.85 Hz (wn 3128.1 rad/s), zeta 0.02912; shaper zvd
#     gain 0.9695 m/m, measured overshoot 70.8 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 97.28673028169497
# fit_percent.creep: 96.16388230168575
# fit_percent.dynamics: 92.06148896844739
/**:
  ros__parameters:
    hysteresis:
      type: pi
      thresholds:
      - 0.0
      - 7.631999999999999
      - 14.646
      - 21.203999999999997
      - 27.413999999999998
      - 37.27800000000001
      - 49.41000000000001
      - 62.388000000000005
      weights:
      - 8.484681567690051e-07
      - 1.42014699182375e-07
      - 2.9617425143219543e-08
      - 1.8311713172761447e-07
      - 4.592454283135524e-08
      - 2.3864822170062647e-07
      - -2.437193039870477e-08
      - 9.799874625077769e-08
      offset: 2.2491424659617225e-06
      initial_state:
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
      static_gain: 0.9980054853093894
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.050270324960302176
        - 0.03850573796185743
        - 0.051155387317421676
        time_constants:
        - 1.3333369500860452
        - 15.097847356503237
        - 150.59738883182553
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3128.069676447363
      zeta: 0.029120960027805384
    static_gain_m_per_v: 1.2457594032294729e-06
