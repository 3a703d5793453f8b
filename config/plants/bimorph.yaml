# Simulated piezo bimorph of "the bimorph paper" (MODELS.md s.2-4; seed 000):
# NI PCI-6221 DAC (16 bit, +-10 V) -> CoreMorrow E01.C3 amplifier (bandwidth 1 kHz)
# -> bimorph cantilever (Bouc-Wen hysteresis + Kelvin-Voigt creep + one mode)
# -> MICRO-EPSILON ILD2300-2 laser sensor (30 nm resolution), 1 kHz sampling.
#
# Tuned to reproduce these published numbers (checked within 15 % by
# test/plant/test_presets.py, which repeats the paper's experiments):
#   - 90 V peak triangles, 10 s period: peak displacement ~120 um;
#   - uncompensated error on those triangles (displacement minus the straight line
#     through the loop end points) -9.07 .. +9.46 um;
#   - 30 V step held 1200 s: log-law fit d0 = 30 um, lambda = 0.0419 per decade
#     (t0 = 0.05 s), creep 5.5 um over 1200 s;
#   - step oscillation dies within ~50 ms (2 % settling, creep switched off).
# Not published, assumed: actuator tip stiffness (scales Kv, Kh only), the mode
# frequency (500 Hz: the paper's 1.48 ms ZVD response and MODELS.md s.4 point to a
# mode near 500 Hz), amplifier gain 15 and limits, sensor noise, temperature
# coefficients (the paper excludes temperature; the profile here is constant at the
# reference, so thermal effects are off until the profile is changed).
/**:
  ros__parameters:
    sample_rate_hz: 1000.0
    plant:
      substeps: 1
      gain_scale: 1.0
      electronics:
        dac_bits: 16
        dac_range_v: 10.0
        amplifier_gain: 15.0          # 0..10 V -> 0..150 V
        bandwidth_hz: 1000.0          # E01.C3 into 2 uF
        saturation_enabled: true
        output_min_v: -30.0
        output_max_v: 150.0
      hysteresis:
        model: bouc_wen
        enabled: true
        linear_gain_m_per_v: 1.3333e-6   # 120 um / 90 V, used when enabled: false
        output_quadratic_per_m: 108.12   # mild branch asymmetry (1/m)
        bouc_wen:
          a_per_v: 0.024751
          beta_per_v: 0.0123753
          gamma_per_v: 0.0123753
          kv_n_per_v: 1.44007e-3         # free strain slope Kv/k = 1.44 um/V
          kh_n: 0.0251942                # Kh/k = 25.2 um
          stiffness_n_per_m: 1000.0
      creep:
        enabled: true
        lambda_per_decade: 0.0419
        t0_s: 0.05
        drive: strain
        tau_min_s: 0.05
        tau_max_s: 5000.0
        n_elements: 12
        fit_t_max_s: 2000.0
      mechanics:
        enabled: true
        natural_frequency_hz: [500.0]
        damping_ratio: [0.025]
        modal_gain: [1.0]
      thermal:
        enabled: true
        reference_c: 22.0
        gain_per_k: 0.0015             # assumed, +0.15 %/K
        creep_per_k: 0.01              # assumed, +1 %/K of the creep drive
        offset_m_per_k: 0.0
        time_constant_s: 60.0
        profile: constant
        ambient_c: 22.0
      sensor:
        enabled: true
        resolution_m: 3.0e-8           # 30 nm
        noise_std_m: 1.5e-8            # assumed
        delay_samples: 0
        offset_m: 0.0
