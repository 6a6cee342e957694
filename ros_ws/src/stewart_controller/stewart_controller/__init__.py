"""Stewart platform geometry and kinematics (Eq. 1-3), the compensation law, leg limits, and the
controller node.

May import: numpy, scipy, wavecomp_common (rclpy only in the node module). Imports nothing of
wave_sim, hinf_filter, wave_predictor or wave_bringup: the simulator uses its geometry, not the
other way round.
"""
