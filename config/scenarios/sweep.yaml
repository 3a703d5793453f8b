# Harmonic sweep for the resonance peak: logarithmic chirp 5 Hz .. 800 Hz, 10 um,
# run it at 5 kHz or more (--set '*:sample_rate_hz=5000') for a 500 Hz mode.
/**/reference_generator:
  ros__parameters:
    scenario: {type: chirp, amplitude_m: 10.0e-6, offset_m: 20.0e-6, f_start_hz: 5.0, f_end_hz: 800.0, start_time_s: 0.0, duration_s: 8.0}
