"""Fault injection (issue 9): sensor faults on /deck/pose_measured, transport and process faults.

Pure module (numpy only). :class:`FaultConfig` is the ``faults`` section of an experiment; every
fault is off by default (a zero duration, count, probability or an empty role), and the graph
then behaves exactly as without this module.

Sensor faults are applied by :class:`SensorFaults` inside wave_sim to the *measured* deck
[heave_m, roll_rad, pitch_rad] of control tick k, in this order:

* step bias: from ``bias_at_s`` on, ``bias_heave_m`` / ``bias_angle_deg`` are added;
* frozen sensor: in ``[frozen_at_s, frozen_at_s + frozen_duration_s)`` the first sample of the
  window is repeated (wave_sim repeats the whole reading, x, y and yaw too, bit for bit, as a stuck
  sensor or a stale driver buffer does);
* spikes: ``spike_count`` ticks drawn without replacement in ``[spike_at_s, spike_at_s +
  spike_window_s)``; each DOF gets ± ``spike_sigma`` × the sensor's white-noise σ (random sign);
* non-finite burst: in ``[nonfinite_at_s, nonfinite_at_s + nonfinite_duration_s)`` every sample
  is NaN (``nan_values``), +Inf (``inf_values``) or alternately NaN / −Inf (``mixed``);
* dropout: in ``[dropout_at_s, dropout_at_s + dropout_duration_s)`` no measurement is published.
  In lockstep the simulator does not wait for a command on such a tick (none can come: the
  chain is driven by the measurement); it steps on after a short wall pause, applying the newest
  valid command it has received (the controller's own hold / neutral-return output once its
  input is stale, else the last command), and counts ``sensor_dropout_ticks``;
* duplicated / out-of-order stamps: on ``stamp_fault_count`` consecutive ticks from
  ``stamp_fault_at_s`` an extra message is published after the real one, stamped with the same
  tick (``duplicate``), with ``stamp_fault_lag_ticks`` ticks earlier (``out_of_order``) or
  alternately both (``both``); its values are the current sample.

Every start time is shifted once by ``U(0, jitter_s)`` from ``np.random.default_rng(seed)``
(``seed`` = run seed + ``faults.seed``), so fault times are random but reproducible.

Transport faults act in the hinf_filter node on /deck/pose_filtered (the predictor's input):
messages dropped with probability ``drop_probability`` and callbacks slowed by ``delay_s`` of wall
time, both inside ``[transport_at_s, transport_at_s + transport_duration_s)`` of sim time.

Process fault: the orchestrator SIGKILLs the process of ``kill_role`` once the sim time reaches
``kill_at_s`` (+ jitter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from wavecomp_common.config import ConfigError, param, validate

#: process roles the orchestrator can kill ('' = none)
KILL_ROLES = ('', 'recorder', 'wave_sim', 'hinf_filter', 'predictor', 'stewart_controller')


class FaultError(ConfigError):
    """Invalid fault-injection settings."""


@dataclass(frozen=True)
class FaultConfig:
    """Injected faults of a run (all off by default). Times are sim time [s]."""

    seed: int = param(
        0, 0, 2**31 - 1, '', 'added to run.seed: seed of the fault times, spikes and drops'
    )
    jitter_s: float = param(
        0.0, 0.0, 3600.0, 's', 'each fault start time is shifted by U(0, jitter_s)'
    )
    # -- sensor faults (wave_sim, /deck/pose_measured)
    nonfinite_at_s: float = param(5.0, 0.0, 86400.0, 's', 'start of the NaN/Inf burst')
    nonfinite_duration_s: float = param(
        0.0, 0.0, 60.0, 's', 'length of the NaN/Inf burst (0 = off)'
    )
    nonfinite_kind: str = param(
        'nan_values',
        choices=('nan_values', 'inf_values', 'mixed'),
        doc="burst samples: NaN, +Inf, or alternately NaN / -Inf (not 'nan': ROS YAML reads it as a float)",
    )
    frozen_at_s: float = param(5.0, 0.0, 86400.0, 's', 'start of the frozen-sensor window')
    frozen_duration_s: float = param(
        0.0, 0.0, 600.0, 's', 'frozen sensor: first value repeated (0 = off)'
    )
    spike_at_s: float = param(5.0, 0.0, 86400.0, 's', 'start of the spike window')
    spike_window_s: float = param(1.0, 0.0, 600.0, 's', 'spikes are drawn at ticks in this window')
    spike_count: int = param(0, 0, 10000, '', 'number of spiked samples (0 = off)')
    spike_sigma: float = param(
        10.0, 0.0, 1000.0, 'σ', 'spike size in sensor white-noise standard deviations'
    )
    dropout_at_s: float = param(5.0, 0.0, 86400.0, 's', 'start of the measurement dropout')
    dropout_duration_s: float = param(0.0, 0.0, 60.0, 's', 'no measurement published (0 = off)')
    stamp_fault_at_s: float = param(
        5.0, 0.0, 86400.0, 's', 'first tick with an extra, badly stamped message'
    )
    stamp_fault_count: int = param(0, 0, 10000, '', 'ticks with an extra message (0 = off)')
    stamp_fault_kind: str = param(
        'both',
        choices=('duplicate', 'out_of_order', 'both'),
        doc='stamp of the extra message: same tick, older tick, or alternately',
    )
    stamp_fault_lag_ticks: int = param(3, 1, 1000, 'ticks', 'out_of_order: how many ticks older')
    bias_at_s: float = param(5.0, 0.0, 86400.0, 's', 'time of the step bias')
    bias_heave_m: float = param(0.0, -1.0, 1.0, 'm', 'heave step bias added from bias_at_s on')
    bias_angle_deg: float = param(
        0.0, -10.0, 10.0, 'deg', 'roll and pitch step bias added from bias_at_s on'
    )
    # -- transport faults (hinf_filter output /deck/pose_filtered)
    transport_at_s: float = param(5.0, 0.0, 86400.0, 's', 'start of the transport-fault window')
    transport_duration_s: float = param(
        0.0, 0.0, 86400.0, 's', 'length of the transport-fault window (0 = off)'
    )
    drop_probability: float = param(
        0.0, 0.0, 1.0, '', 'probability a /deck/pose_filtered message is dropped'
    )
    delay_s: float = param(
        0.0, 0.0, 10.0, 's', 'wall-time delay added to each filter callback (slow node)'
    )
    # -- process fault (orchestrator)
    kill_role: str = param('', choices=KILL_ROLES, doc="node process to SIGKILL ('' = none)")
    kill_at_s: float = param(2.0, 0.0, 86400.0, 's', 'sim time of the SIGKILL')

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise FaultError(str(exc)) from None

    @property
    def sensor_active(self) -> bool:
        """True if any sensor fault is configured."""
        return bool(
            self.nonfinite_duration_s > 0
            or self.frozen_duration_s > 0
            or self.spike_count > 0
            or self.dropout_duration_s > 0
            or self.stamp_fault_count > 0
            or self.bias_heave_m != 0.0
            or self.bias_angle_deg != 0.0
        )

    @property
    def transport_active(self) -> bool:
        """True if a transport fault is configured."""
        return self.transport_duration_s > 0 and (self.drop_probability > 0 or self.delay_s > 0)


class FaultTimes(NamedTuple):
    """Start times [s] after the seeded jitter."""

    nonfinite: float
    frozen: float
    spike: float
    dropout: float
    stamp: float
    bias: float
    transport: float
    kill: float


def fault_times(cfg: FaultConfig, run_seed: int) -> FaultTimes:
    """Jittered start times, drawn in field order from ``default_rng(run_seed + cfg.seed)``."""
    rng = np.random.default_rng(run_seed + cfg.seed)
    base = (
        cfg.nonfinite_at_s,
        cfg.frozen_at_s,
        cfg.spike_at_s,
        cfg.dropout_at_s,
        cfg.stamp_fault_at_s,
        cfg.bias_at_s,
        cfg.transport_at_s,
        cfg.kill_at_s,
    )
    jit = rng.uniform(0.0, cfg.jitter_s, len(base)) if cfg.jitter_s > 0 else np.zeros(len(base))
    return FaultTimes(*(float(b + j) for b, j in zip(base, jit)))


def _tick_range(start_s: float, duration_s: float, dt_s: float) -> range:
    """Ticks k with start ≤ k·dt < start + duration."""
    if duration_s <= 0:
        return range(0)
    k0 = math.ceil(start_s / dt_s - 1e-9)
    k1 = math.ceil((start_s + duration_s) / dt_s - 1e-9)
    return range(k0, k1)


class SensorFaults:
    """Per-tick transformation of the measured deck sample (see the module docstring).

    Args:
        cfg: the fault settings.
        dt_s: control tick period [s].
        noise_sigma: sensor white-noise σ per DOF [m, rad, rad], shape (3,) (spike scale).
        run_seed: the run seed (the RNG seed is ``run_seed + cfg.seed``).

    Call :meth:`apply` once per tick, in tick order.
    """

    def __init__(
        self, cfg: FaultConfig, dt_s: float, noise_sigma: ArrayLike, run_seed: int
    ) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            msg = f'dt_s: {dt_s!r} must be a finite number > 0 s'
            raise FaultError(msg)
        self.cfg, self.dt_s = cfg, float(dt_s)
        self.times = fault_times(cfg, run_seed)
        rng = np.random.default_rng([run_seed + cfg.seed, 1])
        sigma = np.asarray(noise_sigma, dtype=float).reshape(3)
        self.nonfinite_ticks = _tick_range(self.times.nonfinite, cfg.nonfinite_duration_s, dt_s)
        self.frozen_ticks = _tick_range(self.times.frozen, cfg.frozen_duration_s, dt_s)
        self.dropout_ticks = _tick_range(self.times.dropout, cfg.dropout_duration_s, dt_s)
        k0 = math.ceil(self.times.stamp / dt_s - 1e-9)
        self.stamp_ticks = range(k0, k0 + cfg.stamp_fault_count)
        self.bias_tick = math.ceil(self.times.bias / dt_s - 1e-9)
        window = list(_tick_range(self.times.spike, max(cfg.spike_window_s, dt_s), dt_s))
        n = min(cfg.spike_count, len(window))
        chosen = rng.choice(window, size=n, replace=False) if n else np.zeros(0, dtype=int)
        signs = rng.choice((-1.0, 1.0), size=(n, 3))
        self.spikes = {int(k): cfg.spike_sigma * sigma * s for k, s in zip(chosen, signs)}
        deg = math.radians(1.0)
        self._bias = np.array(
            [cfg.bias_heave_m, cfg.bias_angle_deg * deg, cfg.bias_angle_deg * deg]
        )
        self._frozen_value: np.ndarray | None = None
        self.counts = {
            'nonfinite': 0,
            'frozen': 0,
            'spikes': 0,
            'dropout': 0,
            'duplicate': 0,
            'out_of_order': 0,
            'biased': 0,
        }

    def apply(self, k: int, meas: ArrayLike) -> list[tuple[int, np.ndarray]]:
        """Messages to publish at tick ``k`` for the sample ``meas`` (3,): (stamp tick, values).

        Empty = dropout (publish nothing); the first entry is the tick's own message, a second
        one is an extra message with a duplicated or older stamp.
        """
        y = np.asarray(meas, dtype=float).reshape(3).copy()
        if k >= self.bias_tick and np.any(self._bias != 0.0):
            y += self._bias
            self.counts['biased'] += 1
        if k in self.frozen_ticks:
            if self._frozen_value is None:
                self._frozen_value = y.copy()
            y = self._frozen_value.copy()
            self.counts['frozen'] += 1
        if k in self.spikes:
            y += self.spikes[k]
            self.counts['spikes'] += 1
        if k in self.nonfinite_ticks:
            kind = self.cfg.nonfinite_kind
            if kind == 'nan_values' or (kind == 'mixed' and k % 2 == 0):
                y[:] = np.nan
            else:
                y[:] = np.inf if kind == 'inf_values' else -np.inf
            self.counts['nonfinite'] += 1
        if k in self.dropout_ticks:
            self.counts['dropout'] += 1
            return []
        out = [(k, y)]
        if k in self.stamp_ticks:
            kind = self.cfg.stamp_fault_kind
            i = k - self.stamp_ticks.start
            if kind == 'duplicate' or (kind == 'both' and i % 2 == 0):
                out.append((k, y.copy()))
                self.counts['duplicate'] += 1
            else:
                out.append((max(0, k - self.cfg.stamp_fault_lag_ticks), y.copy()))
                self.counts['out_of_order'] += 1
        return out

    def is_frozen(self, k: int) -> bool:
        """True if tick ``k`` is inside the frozen-sensor window."""
        return k in self.frozen_ticks

    def is_dropout(self, k: int) -> bool:
        """True if tick ``k`` publishes no measurement."""
        return k in self.dropout_ticks
