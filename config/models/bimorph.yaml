# Compensator models for the 'bimorph' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 1.18932e-06 m/V (1.189 um/V)
#   hysteresis: fit 99.94 %  from run 1, run 2, run 3, run 4, run 5, run 6
#     model bouc_wen, b 0.01237 /V, g 0.01237 /V, quadratic output map
#     model error -0.082 .. 0.0775 um
#     records start from: first sample
#     held-out selection (last samples of every record not fitted):
#       data: 9 reversals, displacement lags them by 0 samples (rate dependent: False), reversal levels spread 42.9 % of the range
#       candidate                                  params  fit train %  fit held-out %
#       bouc_wen                                        8       99.897          99.193  <- chosen
#       shaped_pi n=12                                109       99.862          95.685
#       shaped_pi n=10                                 91       99.839          93.546
#       shaped_pi n=3                                  28       99.113          93.490
#       shaped_pi n=8                                  73       99.829          92.573
#       modified_pi n=4                                11       98.513          92.473
#       modified_pi n=3                                10       98.334          92.370
#       shaped_pi n=6                                  55       99.800          91.746
#       pi n=3                                          4       97.436          90.398
#       pi n=4                                          5       97.585          90.198
#       modified_pi n=8                                15       98.838          89.781
#       shaped_pi n=4                                  37       99.598          89.646
#   creep: fit 99.78 %  from run 7
#     linear creep: a = 0.9814 m/m, tau = 0.0792, 0.381, 1.52, 6.18, 28.2, 206 s
#     static gain of (hysteresis inverse + actuator): 1.169 m/m
#     measured drift 4.35 um over 300 s hold
#   dynamics: fit 93.61 %  from run 8
#     mode 497.55 Hz (wn 3126.2 rad/s), zeta 0.0286; shaper zvd
#     1-sigma: 0.0638 Hz, zeta 0.000135 (fitted on one step)
#     gain 0.9885 m/m, measured overshoot 70.8 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 99.93632538831872
# fit_percent.creep: 99.7786450829627
# fit_percent.dynamics: 93.61077150565842
/**:
  ros__parameters:
    hysteresis:
      type: bouc_wen
      b_per_v: 0.012371560195195948
      g_per_v: 0.012371560195195613
      coefficients:
      - 2.1282798139394317e-09
      - 1.4440063806006617e-06
      - -6.250358391770359e-07
      - 2.2574707587936653e-10
      - -1.949254249136558e-10
      - 4.584926959426016e-11
      x0_v: 0.0
      max_step_v: 0.525
      x_range_v:
      - -120.0
      - 195.0
    creep:
      type: linear
      static_gain: 0.9814325032886945
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.03039548432168391
        - 0.026468763555811178
        - 0.024834851063340484
        - 0.026331576119355476
        - 0.029434969855587398
        - 0.04977584592048842
        time_constants:
        - 0.07919077131121562
        - 0.38095534840424183
        - 1.515564108536383
        - 6.183142379861943
        - 28.195728552626214
        - 205.5073423579073
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3126.222038504361
      zeta: 0.028603534758274304
    static_gain_m_per_v: 1.1893247265640927e-06
