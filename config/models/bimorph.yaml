# Compensator models for the 'bimorph' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 1.24576e-06 m/V (1.246 um/V)
#   hysteresis: fit 98.99 %  from run 1, run 2, run 3
#     model modified_pi, 12 operators
#     mean |error| (um) per operator count: 
#     model error -0.853 .. 1.02 um
#   creep: fit 96.82 %  from run 4
#     linear creep: a = 0.9865 m/m, tau = 0.112, 0.476, 2.18, 8.61, 33.8, 231 s
#     static gain of (hysteresis inverse + actuator): 1.168 m/m
#     measured drift 4.32 um over 300 s hold
#   dynamics: fit 93.16 %  from run 5
#     mode 497.45 Hz (wn 3125.6 rad/s), zeta 0.02879; shaper zvd
#     gain 0.9867 m/m, measured overshoot 70.8 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 98.99486654271855
# fit_percent.creep: 96.81633180124638
# fit_percent.dynamics: 93.16232250985232
/**:
  ros__parameters:
    hysteresis:
      type: modified_pi
      pi:
        type: pi
        thresholds:
        - 0.0
        - 5.201999999999997
        - 10.080000000000002
        - 14.706
        - 19.122
        - 23.364000000000008
        - 27.468000000000007
        - 33.168
        - 41.49000000000001
        - 49.47600000000001
        - 57.204
        - 71.74800000000002
        weights:
        - 8.061366789258334e-07
        - -1.775129512189672e-08
        - 2.530604361288911e-09
        - 1.8625987188501765e-07
        - 6.088210022945614e-08
        - 1.0129382384275959e-08
        - 1.155892023955231e-07
        - 6.705408727662419e-08
        - 9.185732179653348e-08
        - -1.6066450013932313e-07
        - 3.961231696616157e-07
        - -2.1464060152631708e-07
        offset: -5.2419424075420905e-05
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
        - 0.0
      dead_zone:
        thresholds:
        - -4.079078028069701e-05
        - -2.782727701187203e-05
        - -1.3591212574023446e-05
        - 0.0
        - 1.3591212574023446e-05
        - 2.9590647410659445e-05
        - 4.299112299354267e-05
        weights:
        - 0.1455305813154787
        - 0.09302656201385419
        - -0.04496270592013315
        - 0.9926186379956293
        - -0.14940817139562362
        - 0.16353670669946221
        - 0.04087244376388546
      offset: 5.396713325608742e-05
    creep:
      type: linear
      static_gain: 0.9864574087178657
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.028155010719634204
        - 0.026108139621461697
        - 0.027147077144757666
        - 0.023422248185171506
        - 0.02747999998560604
        - 0.04912290891430159
        time_constants:
        - 0.11201718798717086
        - 0.4758484859837623
        - 2.1836601684168078
        - 8.613357754195647
        - 33.80060287663
        - 230.95939981963264
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3125.5547567583967
      zeta: 0.028791320619592182
    static_gain_m_per_v: 1.2457594032294729e-06
