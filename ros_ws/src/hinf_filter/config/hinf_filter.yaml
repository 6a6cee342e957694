# Default parameters of hinf_filter_node (HinfNodeConfig + HinfConfig as design.*).
# The orchestrator passes the run's values (sample_dt_s; omega0 is re-identified online); see docs/hinf_filter.md.
hinf_filter:
  ros__parameters:
    bypass: false
    gap_reset_s: 0.5
    frozen_after_s: 0.2
    max_abs_position_m: 20.0
    max_abs_angle_rad: 0.8
    design.form: lines
    design.xi: 0.02
    design.omega0_rad_s: 1.1423973285781066
    design.sigma_w: 1.0
    design.sigma_v: 0.05
    design.wave_xi: 1.0
    design.offset_sigma: 0.2
    design.noise_sigma: 0.01
    design.lines_hz:
    - 0.9
    - 1.7
    - 3.3
    design.line_gain: 0.01
    design.interference_gain: 2.0
    design.interference_corner_hz: 0.6
    design.interference_order: 6
    design.bias_sigma: 0.01
    design.gamma_margin: 0.5
    design.discretisation: tustin
    design.sample_dt_s: 0.02
    design.adaptive_omega0: true
    design.adapt_window_s: 180.0
    design.adapt_min_s: 60.0
    design.adapt_announce_s: 1.0
    design.adapt_period_s: 20.0
    design.adapt_smoothing: 0.2
    design.adapt_min_change: 0.05
    design.adapt_warmup_s: 30.0
    design.adapt_blend_s: 5.0
    design.adapt_omega_min_rad_s: 0.37699111843077515
    design.adapt_omega_max_rad_s: 1.8849555921538759
