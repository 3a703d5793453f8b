# Simulated unimorph piezocantilever of "the cantilever paper" (Rakotondrabe, Clevy,
# Lutz, IEEE T-ASE 2009; seed 002): PZT/copper, 15 mm x 2 mm x 0.3 mm, dSPACE DAC,
# voltage amplifier, laser sensor.  Bouc-Wen hysteresis + Kelvin-Voigt creep + one
# lightly damped mode behind a band-limited amplifier; 10 kHz sampling so the 477 Hz
# ringing is resolved.
#
# Tuned to reproduce these published numbers (checked within 15 % by
# test/plant/test_presets.py):
#   - 40 V amplitude sine at 0.1 Hz -> deflection amplitude 20 um, hysteresis ~20 %
#     (largest branch gap over the peak-to-peak deflection);
#   - creep ~40 % of the step over 600 s (log-law fit: lambda log10(600 / 0.05));
#   - step response (creep off, as the paper's creep-compensated Fig. 15): overshoot
#     62.5 %, 2 % settling time above 65 ms; harmonic response: resonance peak above
#     20 dB; dynamics cut-off near 3000 rad/s (477 Hz).
# The paper's numbers are not consistent with a single second-order mode (62.5 %
# overshoot means zeta = 0.15, i.e. a ~11 dB peak and ~9 ms settling); here a lightly
# damped mode (zeta = 0.016) behind a 470 Hz amplifier bandwidth meets all three.
# Assumed: amplifier gain 20 and +-150 V limits, bandwidth 470 Hz, tip stiffness,
# sensor resolution/noise, temperature coefficients (constant profile: off).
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
        bandwidth_hz: 470.0
        saturation_enabled: true
        output_min_v: -150.0
        output_max_v: 150.0
      hysteresis:
        model: bouc_wen
        enabled: true
        linear_gain_m_per_v: 5.0e-7      # 20 um / 40 V
        output_quadratic_per_m: 0.0
        bouc_wen:
          a_per_v: 0.05
          beta_per_v: 0.025
          gamma_per_v: 0.025
          kv_n_per_v: 5.3754e-4          # Kv/k = 0.538 um/V
          kh_n: 3.86775e-3               # Kh/k = 3.87 um
          stiffness_n_per_m: 1000.0
      creep:
        enabled: true
        lambda_per_decade: 0.09806      # 0.40 / log10(600 s / 0.05 s)
        t0_s: 0.05
        drive: strain
        tau_min_s: 0.05
        tau_max_s: 5000.0
        n_elements: 12
        fit_t_max_s: 2000.0
      mechanics:
        enabled: true
        natural_frequency_hz: [477.46]  # 3000 rad/s
        damping_ratio: [0.016]
        modal_gain: [1.0]
      thermal:
        enabled: true
        reference_c: 22.0
        gain_per_k: 0.0015             # assumed
        creep_per_k: 0.01              # assumed
        offset_m_per_k: 0.0
        time_constant_s: 30.0
        profile: constant
        ambient_c: 22.0
      sensor:
        enabled: true
        resolution_m: 1.0e-8           # assumed 10 nm
        noise_std_m: 5.0e-9            # assumed
        delay_samples: 0
        offset_m: 0.0
