"""Node-level settings of the filter node (pure: no rclpy).

``ExperimentConfig.filter`` (wave_bringup's FilterSection) inherits :class:`HinfNodeConfig`, so
each key has one declaration and one default; the orchestrator passes the section's values of
these fields to the node unprefixed, and its ``design`` section under ``design.`` (issue 17).
"""

from __future__ import annotations

from dataclasses import dataclass

from wavecomp_common.config import param, validate
from wavecomp_common.pose_bounds import PoseBounds


@dataclass(frozen=True)
class HinfNodeConfig(PoseBounds):
    """Node-level switches of the filter node (not part of the design)."""

    bypass: bool = param(
        False,
        doc='forward the measurement unfiltered (ablation; false = the paper chain with the '
        'H-infinity filter)',
    )
    gap_reset_s: float = param(
        0.5, 0.01, 60.0, 's', 'input gap after which the filter re-initialises'
    )
    frozen_after_s: float = param(
        0.2,
        0.0,
        60.0,
        's',
        'a measurement unchanged (bit for bit) this long is a frozen sensor: rejected (0 = off)',
    )

    def __post_init__(self) -> None:
        validate(self)
