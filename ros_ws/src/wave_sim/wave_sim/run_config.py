"""The run settings the simulator shares with the experiment (pure: no rclpy, no pybullet).

``ExperimentConfig.run`` (wave_bringup's RunConfig) inherits :class:`SimRunConfig` and the
simulator node's :class:`SimConfig` does too, so each of these keys has one declaration, one
default and one range; the orchestrator passes them on as ``sim.<key>`` (issue 17).
"""

from __future__ import annotations

from dataclasses import dataclass

from wavecomp_common.config import ConfigError, param, validate
from wavecomp_common.time_utils import NS


class SimError(ConfigError):
    """Invalid simulation run settings."""


@dataclass(frozen=True)
class SimRunConfig:
    """How the simulator runs: time model, rate, length, seed, scenario, lockstep timeouts."""

    duration_s: float = param(
        120.0,
        0.0,
        86400.0,
        's',
        'sim time to run after start (0 = until stopped; not with a measured record)',
    )
    seed: int = param(1, 0, 2**31 - 1, '', 'seed of every random generator in the run')
    mode: str = param('lockstep', choices=('lockstep', 'realtime'), doc='time model (DESIGN.md §5)')
    control_rate_hz: float = param(50.0, 1.0, 500.0, 'Hz', 'sensor and leg-command tick rate')
    deadline_timeout_s: float = param(
        2.0, 0.001, 60.0, 's', 'lockstep: wall time to wait for a command'
    )
    first_tick_timeout_s: float = param(
        10.0,
        0.001,
        600.0,
        's',
        "lockstep: wall time to wait for the command of tick 0 (every node's first callbacks "
        'are slow; at least deadline_timeout_s)',
    )
    scenario: str = param(
        'sea', choices=('sea', 'step'), doc="'step' = the paper's Fig. 10 heave step test"
    )
    step_height_m: float = param(
        0.5, -1.5, 1.5, 'm', 'step scenario: heave step of the wave platform'
    )
    step_time_s: float = param(5.0, 0.0, 3600.0, 's', 'step scenario: time of the step')

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise SimError(str(exc)) from None


@dataclass(frozen=True)
class SimConfig(SimRunConfig):
    """Run settings of the simulator node: the shared run settings plus the node's own."""

    start_readers: str = param(
        '',
        doc='lockstep: ~/start is refused until these nodes (comma-separated names) read '
        '/deck/pose_measured, every reader it has is matched, and /stewart/leg_command has a '
        'matched writer (empty = no check)',
    )
    autostart: bool = param(False, doc='start ticking at once instead of waiting for ~/start')
    diagnostics_period_s: float = param(1.0, 0.05, 60.0, 's', 'sim-time period of /diagnostics')

    @property
    def start_reader_names(self) -> tuple[str, ...]:
        """The node names of ``start_readers``."""
        return tuple(n.strip() for n in self.start_readers.split(',') if n.strip())

    @property
    def control_dt_ns(self) -> int:
        return int(round(NS / self.control_rate_hz))
