# Default parameters of fft_kalman_node (node name wave_predictor): PredictorNodeConfig + FftKalmanConfig
# (unprefixed). Generated from the dataclasses (test_config_files checks they agree); see docs/predictors.md.
wave_predictor:
  ros__parameters:
    horizon_s: 1.0
    path_dt_s: 0.05
    sample_dt_s: 0.02
    gap_reset_s: 0.5
    coast_limit_s: 1.0
    diagnostics_period_s: 1.0
    fusion_alpha: 0.3
    max_abs_position_m: 20.0
    max_abs_angle_rad: 0.8
    window_s: 120.0
    min_window_s: 10.0
    n_harmonics: 8
    update_period_s: 2.0
    min_update_samples: 16
    zero_pad: 4
    window: hann
    f_min_hz: 0.03
    f_max_hz: 1.0
    min_peak_rel: 0.06
    min_separation_bins: 1.5
    refine_iters: 2
    q_levels:
    - 0.01
    - 0.1
    - 2.0
    - 2.0
    coherence_levels_s:
    - 0.0
    - 0.0
    - 0.0
    - 20.0
    select_horizons_s:
    - 0.25
    - 1.0
    - 4.0
    select_memory_s: 30.0
    crossfade_s: 5.0
    offset_q_rel: 0.05
    r_s: 0.01
    q_weighting: power
    forcing: amplitude
    retune_tol_bins: 0.25
    handover_span_s: 2.0
    handover_ridge: 0.01
    gain_cache_size: 64
    shrink: true
    shrink_memory_s: 600.0
