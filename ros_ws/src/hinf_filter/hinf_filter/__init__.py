"""H-infinity filter design for deck motion (Eq. 4-9), the filter bank and the filter node.

May import: numpy, scipy, python-control (tests), wavecomp_common (rclpy only in the node
module). Imports nothing of wave_bringup; only its offline report (hinf_filter.report) uses
wave_sim's sea and sensor models to make test signals.
"""
