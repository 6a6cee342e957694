"""The ROS environment of wavecomp processes, set in one place.

The pip ROS wheels set none of the variables a ROS install's ``setup.bash`` would. Two cases:

- :func:`apply_ros_defaults`: a process of ours that starts rclpy itself (the CLI, the tests):
  defaults only, a user's own values win (``make`` exports the same ones);
- :func:`run_environment`: a node process of a run: the RMW and discovery range are *set*, not
  defaulted (a shell's ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` must not expose a run; issue 20).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping

#: the RMW every process of a run uses (the one the pip wheels ship)
RMW = 'rmw_fastrtps_cpp'
#: discovery of a run unless asked otherwise (run.discovery_range)
DEFAULT_RANGE = 'LOCALHOST'


def apply_ros_defaults(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Set the ROS variables the pip wheels leave unset, where they are unset; returns ``env``."""
    env = os.environ if env is None else env
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.setdefault('ROS_DISTRO', 'jazzy')
    env.setdefault('RMW_IMPLEMENTATION', RMW)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', DEFAULT_RANGE)
    env.setdefault('MPLBACKEND', 'Agg')
    return env


def run_environment(
    domain_id: int, discovery_range: str = DEFAULT_RANGE, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Environment of a node process of a run: ``base`` (default os.environ) with the pip ROS
    install, the run's domain, and its RMW and discovery range set explicitly.

    ``ROS_STATIC_PEERS`` in ``base`` is kept (multi-host runs list their peers, docs/multihost.md).
    """
    env = dict(os.environ if base is None else base)
    apply_ros_defaults(env)
    env['RMW_IMPLEMENTATION'] = RMW
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env
