# piezo_openloop model written by `piezo-openloop identify` (SI units)
# fit_percent.hysteresis: 99.9378673292824
# fit_percent.creep: 96.82464787828516
# fit_percent.dynamics: 93.1383123933573
/**:
  ros__parameters:
    hysteresis:
      type: bouc_wen
      b_per_v: 0.01237275705785648
      g_per_v: 0.012371459796874396
      coefficients:
      - 8.707975797782543e-10
      - 1.449938300547201e-06
      - -6.279759823326301e-07
      - 2.2393292136082396e-10
      - -1.9203516547033015e-10
      - 4.088163211738418e-11
      x0_v: 0.0
      max_step_v: 0.525
      x_range_v:
      - -120.0
      - 195.0
    creep:
      type: linear
      static_gain: 0.9896143419443078
      gcr:
        type: kelvin_voigt
        static_gain: 0.0
        weights:
        - 0.03161327617831812
        - 0.02566189541576088
        - 0.02227033668917375
        - 0.02381980499165317
        - 0.02624088831490687
        - 0.04818615280142427
        time_constants:
        - 0.16609309435642688
        - 0.7695551497382851
        - 2.8076150476535493
        - 10.116131340840303
        - 39.27521945276375
        - 251.16273336373618
        sample_period: 0.001
    shaper:
      type: zvd
      wn: 3126.1831608852926
      zeta: 0.028899116296102173
    static_gain_m_per_v: 1.1893247265640927e-06
