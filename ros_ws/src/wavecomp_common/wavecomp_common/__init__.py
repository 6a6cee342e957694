"""Shared topic contract of the wavecomp graph: config dataclass validation, ROS parameter
declaration from dataclasses, pose conversions, diagnostics."""
