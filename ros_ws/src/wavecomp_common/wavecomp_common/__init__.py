"""The graph's shared contract: topic names and QoS (contract), config dataclasses with units and
ranges (config) and their ROS parameters (ros_params), pose conversions and plausibility bounds,
diagnostics and rejection counting, the time model's stamp arithmetic, domain leases, the ROS
environment, the node main with its parent watch, bounded spinning, and test support (testing).

May import: numpy, yaml, rclpy and the ROS message packages. Imports no other wavecomp package:
every other package imports this one.
"""

import os as _os

if _os.environ.get('WAVECOMP_PARENT_FD'):  # a node process of a run: watch the parent from here on
    from wavecomp_common.lifeline import watch_parent as _watch_parent

    _watch_parent()
