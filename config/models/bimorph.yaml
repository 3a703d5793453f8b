# Compensator models for the 'bimorph' preset, identified from simulated
# paper experiments; regenerate with: make models
# identified model
#   static gain: 1.18932e-06 m/V (1.189 um/V)
#   hysteresis: fit 99.94 %  from run 1, run 2, run 3, run 4, run 5, run 6
#     model bouc_wen, b 0.01237 /V, g 0.01237 /V, quadratic output map
#     model error -0.0816 .. 0.079 um
#     records start from: first sample
#     held-out selection (last samples of every record not fitted):
#       data: 9 reversals, displacement lags them by 0 samples (rate dependent: False), reversal levels spread 42.9 % of the range
#       candidate                                  params  fit train %  fit held-out %
#       bouc_wen                                        8       99.901          99.252  <- chosen
#       shaped_pi n=12                                109       99.865          95.549
#       shaped_pi n=10                                 91       99.842          93.601
#       shaped_pi n=3                                  28       99.114          93.498
#       shaped_pi n=8                                  73       99.831          92.528
#       modified_pi n=4                                11       98.516          92.517
#       modified_pi n=3                                10       98.336          92.412
#       shaped_pi n=6                                  55       99.803          91.772
#       pi n=3                                          4       97.441          90.421
#       pi n=4                                          5       97.591          90.225
#       modified_pi n=8                                15       98.841          89.826
#       shaped_pi n=4                                  37       99.600          89.670
#   creep: fit 99.78 %  from run 7
#     linear creep: a = 0.9814 m/m, tau = 0.0792, 0.381, 1.52, 6.18, 28.2, 206 s
#     static gain of (hysteresis inverse + actuator): 1.169 m/m
#     measured drift 4.35 um over 300 s hold
#   dynamics: fit 93.61 %  from run 8
#     mode 497.55 Hz (wn 3126.2 rad/s), zeta 0.0286; shaper zvd
#     1-sigma: 0.0638 Hz, zeta 0.000135 (fitted on one step)
#     gain 0.9904 m/m, measured overshoot 70.8 %
# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 99.93618779424277
# fit_percent.creep: 99.77864508302908
# fit_percent.dynamics: 93.6110985905586
/**:
  ros__parameters:
    hysteresis:
      type: bouc_wen
      b_per_v: 0.012373491272669769
      g_per_v: 0.01237349127266864
      coefficients:
      - 1.1646656909418766e-08
      - 1.4414820233153112e-06
      - -6.241670973651351e-07
      - 2.2153475924059442e-10
      - -1.8589499185012615e-10
      - 4.126417751957429e-11
      x0_v: 0.0
      max_step_v: 0.525
      x_range_v:
      - -120.0
      - 195.0
    creep:
      type: linear
      static_gain: 0.9814325175467012
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.030395436236276763
        - 0.026468665835974285
        - 0.02483480281833246
        - 0.026331622059363534
        - 0.029435019387451373
        - 0.049775863921014324
        time_constants:
        - 0.07919076880899385
        - 0.38095384863312654
        - 1.515550828695285
        - 6.183090129971967
        - 28.195574545295468
        - 205.50660458177404
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3126.2230190811206
      zeta: 0.02860350613491526
    static_gain_m_per_v: 1.1893247265640927e-06
