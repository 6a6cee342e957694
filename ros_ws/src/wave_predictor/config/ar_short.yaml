# Default parameters of ar_short_node (node name wave_predictor): PredictorNodeConfig + ArShortConfig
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
    order_s: 10.0
    order: 0
    fit_rate_hz: 10.0
    memory_s: 1800.0
    p0: 100.0
    max_horizon_s: 10.0
    clip_sigma: 6.0
    n_interp_past: 4
    shrink: true
    shrink_memory_s: 600.0
    mix_orders_s: [4.0]
    skill_horizon_s: 0.23
    skill_memory_s: 10.0
