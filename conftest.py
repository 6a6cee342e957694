"""Workspace-wide pytest fixtures: ROS environment and one private DDS domain per test."""

from __future__ import annotations

from wavecomp_common.ros_env import apply_ros_defaults

apply_ros_defaults()

#: the fixtures ros_domain_id and ros_context, and the node harness: wavecomp_common.testing
pytest_plugins = ['wavecomp_common.testing']
