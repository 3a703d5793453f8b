# Harmonic sweep for the resonance peak: logarithmic chirp 5 Hz .. 800 Hz, 10 um about
# 25 um.  Sampled at 5 kHz (set here for every node): at the default 1 kHz the sweep
# would pass the Nyquist frequency at 500 Hz, right at the bimorph's mode.
/**:
  ros__parameters:
    sample_rate_hz: 5000.0
/**/reference_generator:
  ros__parameters:
    scenario: {type: chirp, amplitude_m: 10.0e-6, offset_m: 20.0e-6, f_start_hz: 5.0, f_end_hz: 800.0, start_time_s: 0.0, duration_s: 8.0}
