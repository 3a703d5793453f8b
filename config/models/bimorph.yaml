# Compensator models for the 'bimorph' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 1.18932e-06 m/V (1.189 um/V)
#   hysteresis: fit 99.94 %  from run 1, run 2, run 3, run 4, run 5, run 6
#     model bouc_wen, b 0.01238 /V, g 0.01238 /V, quadratic output map
#     model error -0.0807 .. 0.0786 um
#     records start from: first sample
#     held-out selection (last samples of every record not fitted):
#       data: 9 reversals, displacement lags them by 0 samples (rate dependent: False), reversal levels spread 42.9 % of the range
#       candidate                                  params  fit train %  fit held-out %
#       bouc_wen                                        8       99.901          99.240  <- chosen
#       shaped_pi n=12                                109       99.865          95.033
#       shaped_pi n=10                                 91       99.842          93.824
#       shaped_pi n=3                                  28       99.114          93.505
#       modified_pi n=4                                11       98.517          92.538
#       shaped_pi n=8                                  73       99.832          92.536
#       modified_pi n=3                                10       98.337          92.431
#       shaped_pi n=6                                  55       99.803          91.887
#       pi n=3                                          4       97.440          90.442
#       pi n=4                                          5       97.590          90.247
#       modified_pi n=8                                15       98.842          89.855
#       shaped_pi n=4                                  37       99.600          89.655
#   creep: fit 99.28 %  from run 7
#     linear creep: a = 0.9835 m/m, tau = 0.0978, 0.553, 2.5, 9.62, 37.9, 249 s
#     static gain of (hysteresis inverse + actuator): 1.171 m/m
#     measured drift 4.35 um over 300 s hold
#   dynamics: fit 93.53 %  from run 8
#     mode 497.55 Hz (wn 3126.2 rad/s), zeta 0.02867; shaper zvd
#     1-sigma: 0.0647 Hz, zeta 0.000137 (fitted on one step)
#     gain 0.9898 m/m, measured overshoot 70.8 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 99.9367827007098
# fit_percent.creep: 99.28138906047153
# fit_percent.dynamics: 93.5309665375489
/**:
  ros__parameters:
    hysteresis:
      type: bouc_wen
      b_per_v: 0.01237916069221376
      g_per_v: 0.012379160692212596
      coefficients:
      - 1.0509758349557478e-08
      - 1.4421058089533644e-06
      - -6.243773464556177e-07
      - 2.2329097206154237e-10
      - -1.9158891764847982e-10
      - 4.3871234346010814e-11
      x0_v: 0.0
      max_step_v: 0.525
      x_range_v:
      - -120.0
      - 195.0
    creep:
      type: linear
      static_gain: 0.9835401673614058
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.03304332203009057
        - 0.02956167654752323
        - 0.025492291989219883
        - 0.024032069074056157
        - 0.026800837282451362
        - 0.04877888594870057
        time_constants:
        - 0.09775087171771561
        - 0.5533939824191568
        - 2.4962922484386842
        - 9.622967400858867
        - 37.868233211942695
        - 249.22559431166962
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3126.212717053832
      zeta: 0.028671537013316956
    static_gain_m_per_v: 1.1893247265640927e-06
