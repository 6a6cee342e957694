# Default parameters of the ar_ls predictor node (node name wave_predictor): PredictorNodeConfig + ArLsConfig
# (unprefixed). Generated from the dataclasses (test_config_files checks they agree); see docs/predictors.md.
wave_predictor:
  ros__parameters:
    max_abs_position_m: 20.0
    max_abs_angle_rad: 0.8
    horizon_s: 1.0
    path_dt_s: 0.05
    gap_reset_s: 0.5
    coast_limit_s: 1.0
    fusion_alpha: 0.3
    sample_dt_s: 0.02
    diagnostics_period_s: 1.0
    shrink: true
    shrink_memory_s: 600.0
    order_s: 30.0
    order: 0
    fit_rate_hz: 20.0
    memory_s: 1800.0
    refit_period_s: 10.0
    ridge_rel: 1.0e-08
    pairs_per_lag: 10.0
    max_horizon_s: 5.0
    clip_sigma: 6.0
    n_interp_past: 4
