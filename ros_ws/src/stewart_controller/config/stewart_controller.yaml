# Default parameters of stewart_controller_node (ROS 2 params file). Units are in the names.
# The orchestrator overrides controller.*_delay_s / actuator_lag_s with the graph's real values
# (lead time tau = actuator_delay_s + actuator_lag_s + sensor_delay_s + filter_delay_s) and
# geometry.* with the run's (shared with wave_sim). Ranges: parameter descriptors, docs/stewart_controller.md.
stewart_controller:
  ros__parameters:
    geometry.base_radius_m: 2.4
    geometry.top_radius_m: 1.8
    geometry.base_pair_angle_deg: 20.0
    geometry.top_pair_angle_deg: 20.0
    geometry.neutral_height_m: 2.2
    geometry.leg_min_m: 1.7
    geometry.leg_max_m: 3.3
    geometry.leg_speed_max_mps: 1.0
    geometry.leg_accel_max_mps2: 8.0
    geometry.leg_force_max_n: 150000.0
    geometry.joint_angle_max_deg: 65.0
    geometry.pad_size_m: 5.0
    geometry.pad_thickness_m: 0.15
    geometry.top_mass_kg: 600.0
    geometry.payload_kg: 1000.0
    geometry.leg_mass_kg: 60.0
    controller.pad_height_m: 2.2
    controller.yaw_hold: true
    controller.actuator_delay_s: 0.15
    controller.actuator_lag_s: 0.05
    controller.sensor_delay_s: 0.01
    controller.filter_delay_s: 0.0
    controller.stale_timeout_s: 0.25
    controller.neutral_return_after_s: 2.0
    controller.neutral_return_speed_mps: 0.1
    controller.velocity_feedforward: true
    controller.projection_iterations: 20
    controller.cond_max: 1000.0
    control_dt_s: 0.02
    diagnostics_period_s: 1.0
    max_abs_position_m: 20.0
    max_abs_angle_rad: 0.8
