# The thesis's Thorlabs PB4VB2S bender (seed 001) with its identified Bouc-Wen model
# and mass-spring-damper (thesis eq. 2.2, Table 2.2; MODELS.md s.5):
#   M = 9.4023e-4 kg, b = 5.2 N s/m, k = 24579 N/m, A = 0.008743, beta = 0.00637,
#   gamma = 0.0144905 (1/V), Kv = 0.048676 N/V, Kh = 1.9767 N.
# The mass-spring-damper is the mechanics mode below: wn = sqrt(k/M) = 5113 rad/s
# (813.74 Hz), zeta = b / (2 sqrt(k M)) = 0.54085 (test_models.py checks this plant
# against eq. 2.2 integrated directly).
# Set-up: dSPACE MicroLabBox DAC (+-10 V, 16 bit), FLC A400DI amplifier (x20, DC to MHz:
# no bandwidth limit), 150 V saturation block (drive limit), Keyence LK-G87 sensor
# (repeatability 0.2 um, display step 0.01 um).
# Not identified in the thesis, assumed here: creep (lambda 0.02 per decade: the thesis
# notes creep was not modelled), temperature coefficients (the thesis saw the stroke
# drop in the hot season: gain -0.3 %/K; constant profile: off until changed), sensor
# noise 0.1 um rms.  Note: the identified gains give ~1.9 um/V (110 um at ~60 V).
/**:
  ros__parameters:
    sample_rate_hz: 10000.0
    plant:
      substeps: 1
      gain_scale: 1.0
      electronics:
        dac_bits: 16
        dac_range_v: 10.0
        amplifier_gain: 20.0
        bandwidth_hz: 0.0
        saturation_enabled: true
        output_min_v: -150.0
        output_max_v: 150.0
      hysteresis:
        model: bouc_wen
        enabled: true
        linear_gain_m_per_v: 1.8e-6
        output_quadratic_per_m: 0.0
        bouc_wen:
          a_per_v: 0.008743
          beta_per_v: 0.00637
          gamma_per_v: 0.0144905
          kv_n_per_v: 0.048676
          kh_n: 1.9767
          stiffness_n_per_m: 24579.0
      creep:
        enabled: true
        lambda_per_decade: 0.02
        t0_s: 0.05
        drive: strain
        tau_min_s: 0.05
        tau_max_s: 5000.0
        n_elements: 12
        fit_t_max_s: 2000.0
      mechanics:
        enabled: true
        natural_frequency_hz: [813.739]
        damping_ratio: [0.540847]
        modal_gain: [1.0]
      thermal:
        enabled: true
        reference_c: 22.0
        gain_per_k: -0.003
        creep_per_k: 0.01
        offset_m_per_k: 0.0
        time_constant_s: 60.0
        profile: constant
        ambient_c: 22.0
      sensor:
        enabled: true
        resolution_m: 1.0e-8
        noise_std_m: 1.0e-7
        delay_samples: 0
        offset_m: 0.0
