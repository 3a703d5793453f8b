# The thesis's Thorlabs PB4VB2S bender (seed 001) with its identified port-Hamiltonian
# two-hysteron model (thesis eq. 2.5/2.6, Table 2.1; MODELS.md s.5):
#   M = 1.0148e-3 kg, k = 24579 N/m, b = 3.7356 N s/m, alpha = 0.046311 C/m,
#   C = [5.6425e-7, 5.2125e-7] F, conductances 1/rho = [0.6002, 1.1528e-4] S,
#   dead zones d = [14.5126, 8.6838] V.
# Its reduced model is 45.64 / (s^2 + 22017 s + 2.422e7) (eq. 3.9; test_models.py).
# The PHS carries its own mass dynamics; mechanics below is off (extra modes only).
# Set-up as thesis_bw.yaml: MicroLabBox DAC, A400DI (x20, wide band), 150 V limit,
# LK-G87 sensor.  Assumed (not identified): creep driven by the voltage (lambda 0.02
# per decade), temperature coefficients (constant profile: off), sensor noise.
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
        model: phs
        enabled: true
        linear_gain_m_per_v: 1.884e-6   # alpha / k, used when enabled: false
        output_quadratic_per_m: 0.0
        phs:
          mass_kg: 1.0148e-3
          stiffness_n_per_m: 24579.0
          damping_n_s_per_m: 3.7356
          transducer_ratio_c_per_m: 0.046311
          capacitance_f: [5.6425e-7, 5.2125e-7]
          conductance_s: [0.6002, 1.1528e-4]
          deadzone_width_v: [14.5126, 8.6838]
          refine_levels: 4
      creep:
        enabled: true
        lambda_per_decade: 0.02
        t0_s: 0.05
        drive: voltage
        tau_min_s: 0.05
        tau_max_s: 5000.0
        n_elements: 12
        fit_t_max_s: 2000.0
      mechanics:
        enabled: false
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
