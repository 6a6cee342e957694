"""H-infinity filter design for deck motion (Eq. 4-9), the filter bank and the filter node.

May import: numpy, scipy, python-control (tests), wavecomp_common (rclpy only in the node
module). Imports nothing of wave_bringup or wave_sim: its offline report (hinf_filter.report)
takes the deck record as an argument (``wavecomp filter-report`` gives it the simulator's).
"""
