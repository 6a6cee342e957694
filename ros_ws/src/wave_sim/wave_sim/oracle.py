"""The oracle: the simulator's own future deck motion. SIMULATION ONLY — the upper bound.

It lives with the simulator (issue 16): an ordinary predictor registered by the entry point
``oracle = wave_sim.oracle:ORACLE`` of the group ``wavecomp.predictors``, whose spec
(:data:`ORACLE`) names what its node mirrors of the simulator. The chain's packages (hinf_filter,
wave_predictor, stewart_controller) import nothing from wave_sim; the console script
``oracle_node`` is this module's :func:`main`.

The oracle knows the seeded wave field and ship model (:class:`wave_sim.ship.DeckMotionModel`,
a deterministic pure function of time for a seed), so it can read the deck motion at any future
time. It is the best any predictor could do and exists only to bound the others; it cannot be
built for a real ship.

What the deck does. The simulator does not put the model's motion g(t) on the deck directly: its
3-DOF wave platform (:class:`wave_sim.wave_platform.WavePlatformReference`, paper Table 1) clips
each target to the platform's stroke and then limits the rate, once per physics step h::

    r_0 = clip(g(0))                                   (reset at t = 0)
    r_n = r_{n−1} + clip(clip(g(n h)) − r_{n−1}, ±rate·h),   n = 1, 2, …

and the PyBullet deck tracks r (a servo; its tracking error is the tiny remainder). At Beaufort 5
the 0.5 m/s heave speed limit binds, so r departs from g and an oracle of g is no upper bound.
With a platform replica (:class:`PlatformReplica`) the oracle reads r instead: a
WavePlatformReference of its own, with the simulator's limits and physics step, reset at t = 0 to
the same start pose and stepped through the same targets by the same code (``run``, which is
``step`` bit for bit). Between grid points r(t) is interpolated linearly, as the simulator's deck
servo follows the reference with its rate; before t = 0 it is r_0 (the deck stood still).

r_n depends only on g at the grid points up to n, all known to the oracle, so "copy the replica
at the newest input and step the copy through the horizon" gives the same numbers as stepping the
one replica on: the oracle keeps its replica run ahead to the farthest time it was asked about
and a few seconds of its grid states behind, and each new input costs only the few new physics
steps (5 per 50 Hz tick at 250 Hz physics) instead of a roll-out over the whole horizon. The
recursion does not amplify a difference in its inputs (|Δr_n| ≤ max(|Δr_{n−1}|, |Δg_n|)), so the
last-bit differences of the grid times against the simulator's stay at 1e-15.

What it forecasts. The graph's input ``y(t)`` (/deck/pose_filtered, stamped t) is the *filtered
measurement*, which lags the true deck by the sensor + filter delay ``d = input_delay_s``:
``y(t) ≈ deck(t − d)``. The controller chooses its horizon assuming a forecast **of that input**
(it adds the input delay to the actuator delay itself), so the oracle returns, for the same
semantics as every other predictor::

    ŷ(t_last + h) = r(t_last + h − d) + δ        (r = the model's motion g without a replica),

``δ`` an optional constant correction = (latest /deck/pose_true sample − r at its stamp),
which is the deck's tracking error when the node's sea/ship/seed/platform parameters match
wave_sim's and absorbs a mismatch otherwise (e.g. a deck driven by a measured record). Set
``input_delay_s = 0`` to forecast the true deck itself.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Protocol

import numpy as np

from wave_predictor.base import Predictor, PredictorError
from wave_predictor.registry import PredictorSpec
from wave_sim.run_config import SimRunConfig
from wave_sim.sea import SeaConfig
from wave_sim.ship import DeckMotionModel, ShipConfig
from wave_sim.wave_platform import HeaveStep, WavePlatformLimits, WavePlatformReference
from wave_sim.world import WorldConfig
from wavecomp_common.config import ConfigError, param, subset, validate


class MotionModel(Protocol):
    """What the oracle needs of :class:`wave_sim.ship.DeckMotionModel`."""

    def motion(self, t: Any) -> np.ndarray:
        """(3,) for scalar t or (n, 3) for an (n,) array: [heave_m, roll_rad, pitch_rad]."""


class PlatformReference(Protocol):
    """What the replica needs of :class:`wave_sim.wave_platform.WavePlatformReference`."""

    dt_s: float
    counts: dict[str, int]

    @property
    def hrp(self) -> np.ndarray:
        """Current reference (3,)."""

    def reset(self, hrp: Any = None) -> None:
        """Restart at ``hrp`` (3,), clipped into the position limits."""

    def run(self, targets_hrp: Any) -> tuple[np.ndarray, np.ndarray]:
        """Step through (n, 3) targets: (n, 3) references and (n, 3) rates."""


@dataclasses.dataclass(frozen=True)
class OracleConfig:
    """Tunables of :class:`OraclePredictor` (the sea/ship/seed come with the model)."""

    input_delay_s: float = param(
        0.0, 0.0, 5.0, 's', 'sensor + filter delay of the input: forecast model(t + h − delay)'
    )
    use_true_offset: bool = param(True, doc='add (pose_true − model) at the latest true stamp')

    def __post_init__(self) -> None:
        validate(self)


class PlatformReplica:
    """The wave platform's reference r(t) [heave_m, roll_rad, pitch_rad] as the simulator realises it.

    Args:
        target: the deck target g(t) the simulator feeds its platform (DeckMotionModel or the
            step scenario's HeaveStep).
        reference: a fresh WavePlatformReference with the simulator's limits and physics step
            ``dt_s`` = h; the replica resets it to g(0) and owns it.
        keep_s: grid states kept behind the time given to :meth:`forget_before` [s].

    Reads at any t ≥ 0 that is not older than the kept history: r(t) on the grid t_n = n·h,
    linear between grid points, r(t < 0) = r_0. A read older than the history (never in a run:
    inputs come in time order) re-runs the replica from t = 0, exact but slow.
    """

    #: targets evaluated per call of the model while catching up (bounds the memory of one call)
    CHUNK = 2048

    def __init__(
        self, target: MotionModel, reference: PlatformReference, keep_s: float = 2.0
    ) -> None:
        h = float(reference.dt_s)
        if not (h > 0.0 and math.isfinite(h)) or not (keep_s >= 0.0 and math.isfinite(keep_s)):
            msg = f'oracle: platform replica needs dt_s > 0 and keep_s >= 0, got {h!r}, {keep_s!r}'
            raise PredictorError(msg)
        self.target, self.reference, self.h, self.keep_s = target, reference, h, float(keep_s)
        self.restarts = 0  # re-runs from t = 0 (reads older than the history)
        self._restart()
        self.restarts = 0

    def _restart(self) -> None:
        self.reference.reset(np.asarray(self.target.motion(0.0), dtype=float).reshape(3))
        self._n0 = 0  # grid index of self._rows[0]
        self._rows = np.asarray(self.reference.hrp, dtype=float).reshape(1, 3)
        self.restarts += 1

    @property
    def newest_index(self) -> int:
        """Grid index n of the newest replica state (the replica has been stepped to t = n·h)."""
        return self._n0 + self._rows.shape[0] - 1

    def _extend(self, n_max: int) -> None:
        """Step the replica on to grid index n_max (the targets g(n h) in chunks of CHUNK)."""
        while self.newest_index < n_max:
            n1 = self.newest_index + 1
            n = np.arange(n1, min(n_max, n1 + self.CHUNK - 1) + 1)
            goal = np.asarray(self.target.motion(n * self.h), dtype=float).reshape(n.size, 3)
            hrp, _vel = self.reference.run(goal)
            self._rows = np.concatenate([self._rows, hrp])

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """r at times t_s (k,) [s] → (k, 3)."""
        u = np.maximum(np.asarray(t_s, dtype=float).reshape(-1), 0.0) / self.h
        i = np.floor(u).astype(np.int64)
        w = (u - i)[:, None]
        if i.size == 0:
            return np.zeros((0, 3))
        if int(i.min()) < self._n0:
            self._restart()
        self._extend(int(i.max()) + 1)
        j = i - self._n0
        return (1.0 - w) * self._rows[j] + w * self._rows[j + 1]

    def forget_before(self, t_s: float) -> None:
        """Drop grid states older than t_s − keep_s (the newest state is always kept)."""
        n_keep = int(math.floor((t_s - self.keep_s) / self.h)) - 1
        drop = min(n_keep - self._n0, self._rows.shape[0] - 1)
        if drop > 0:
            self._rows = self._rows[drop:]
            self._n0 += drop

    @property
    def counts(self) -> dict[str, int]:
        """The replica's clip counters (up to the newest state it was stepped to)."""
        return dict(self.reference.counts)


class OraclePredictor(Predictor):
    """ŷ(t_last + h) = r(t_last + h − input_delay_s) [+ δ]: truth, simulation only.

    ``r`` is the deck reference the wave platform realises when ``platform`` (a
    :class:`PlatformReplica` of the simulator's) is given, else the model's motion itself (an
    offline record made of the model alone). ``channels`` selects which of [heave, roll, pitch]
    the input carries (all three in the graph; one in a single-column offline evaluation).
    :meth:`observe_truth` always takes the full (3,) true deck vector. :meth:`reset` forgets the
    samples and δ but keeps the replica: it models the simulator, which goes on.
    """

    name = 'oracle'

    def __init__(
        self,
        sample_dt_s: float,
        model: MotionModel,
        config: OracleConfig | None = None,
        input_delay_s: float | None = None,
        channels: tuple[int, ...] = (0, 1, 2),
        platform: PlatformReplica | None = None,
    ) -> None:
        super().__init__(sample_dt_s)
        self.channels = tuple(int(c) for c in channels)
        if not self.channels or any(c not in (0, 1, 2) for c in self.channels):
            msg = f'oracle: channels must be a subset of (0, 1, 2) = heave, roll, pitch, got {channels!r}'
            raise PredictorError(msg)
        cfg = config or OracleConfig()
        if input_delay_s is not None:
            cfg = dataclasses.replace(cfg, input_delay_s=float(input_delay_s))
        self.config = cfg
        self.model = model
        self.platform = platform
        self._offset = np.zeros(3)
        self._n_truth = 0

    @property
    def input_delay_s(self) -> float:
        return self.config.input_delay_s

    def deck(self, t_s: np.ndarray) -> np.ndarray:
        """The deck the oracle knows at times t_s (k,) → (k, 3): r(t) through the replica, else g(t)."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if self.platform is not None:
            return self.platform.at(t)
        return np.asarray(self.model.motion(t), dtype=float).reshape(t.size, 3)

    def observe_truth(self, t_s: float, y_true: np.ndarray) -> None:
        """A /deck/pose_true sample (3,): updates the correction δ = y_true − r(t_s)."""
        y_true = np.asarray(y_true, dtype=float).reshape(-1)
        if y_true.shape != (3,) or not np.all(np.isfinite(y_true)) or not np.isfinite(t_s):
            msg = f'oracle: invalid truth sample {y_true!r} at t={t_s}'
            raise PredictorError(msg)
        if self.config.use_true_offset:
            self._offset = y_true - self.deck(np.array([float(t_s)]))[0]
        self._n_truth += 1

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        if y.size != len(self.channels):
            msg = f'oracle: expected {len(self.channels)} channels {self.channels}, got {y.size}'
            raise PredictorError(msg)
        if self.platform is not None:  # forecasts read from t − d on; truth stamps come near t
            self.platform.forget_before(t_s - self.config.input_delay_s)

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self._t_last is not None
        out = self.deck(self._t_last + horizons_s - self.config.input_delay_s) + self._offset
        return out[:, self.channels]

    def _reset(self) -> None:
        self._offset = np.zeros(3)
        self._n_truth = 0

    @property
    def healthy(self) -> bool:
        return self._t_last is not None

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(
            input_delay_s=self.config.input_delay_s,
            truth_offset=[float(v) for v in self._offset],
            n_truth=self._n_truth,
            label='ORACLE (simulation only: reads the future from the seed)',
            platform_limited=self.platform is not None,
        )
        if self.platform is not None:
            out['platform_clips'] = self.platform.counts
        return out


def build_deck_model(sea: Any = None, ship: Any = None, seed: int = 1) -> MotionModel:
    """wave_sim's DeckMotionModel for a sea/ship config and seed (defaults: Beaufort 4, vessel)."""
    return DeckMotionModel(
        sea if sea is not None else SeaConfig(),
        ship if ship is not None else ShipConfig(),
        int(seed),
    )


def build_step_target(height_m: float, time_s: float) -> MotionModel:
    """wave_sim's step-scenario deck target (HeaveStep): heave ``height_m`` from ``time_s`` on."""
    return HeaveStep(height_m, time_s)


def build_platform_replica(
    target: MotionModel, limits: Any = None, physics_hz: float = 250.0
) -> PlatformReplica:
    """A replica of wave_sim's wave platform (WavePlatformLimits ``limits``, default Table 1) at ``physics_hz``."""
    if not (physics_hz > 0.0 and math.isfinite(physics_hz)):
        msg = f'oracle: physics_hz must be a finite number > 0, got {physics_hz!r}'
        raise PredictorError(msg)
    ref = WavePlatformReference(
        limits if limits is not None else WavePlatformLimits(), 1.0 / physics_hz
    )
    return PlatformReplica(target, ref)


#: The oracle's ``seed`` parameter: the seed of wave_sim's DeckMotionModel (SimRunConfig.seed)
OracleSeed = subset(
    SimRunConfig, ('seed',), 'OracleSeed', "The oracle's seed: the simulator's sim.seed.", __name__
)
#: The oracle's ``world.physics_hz``: the simulator's physics rate, the step of its wave-platform
#: reference (WorldConfig.physics_hz)
OracleWorld = subset(
    WorldConfig,
    ('physics_hz',),
    'OracleWorld',
    "The oracle's world.physics_hz: the simulator's physics rate (its wave-platform step).",
    __name__,
)
#: The oracle's ``sim.scenario``, ``sim.step_height_m``, ``sim.step_time_s``: the simulator's
#: deck target (SimRunConfig's fields)
OracleScenario = subset(
    SimRunConfig,
    ('scenario', 'step_height_m', 'step_time_s'),
    'OracleScenario',
    "The oracle's sim.scenario / sim.step_*: the simulator's deck target (the sea or the step).",
    __name__,
)


def oracle_sections() -> dict[str, tuple[str, type]]:
    """What the oracle's node mirrors of the simulator, under the simulator's parameter names:
    factory keyword → (ROS parameter prefix, config class)."""
    return {
        'sea': ('sea.', SeaConfig),
        'ship': ('ship.', ShipConfig),
        'platform': ('wave_platform.', WavePlatformLimits),
        'world': ('world.', OracleWorld),
        'scenario': ('sim.', OracleScenario),
        'seed': ('', OracleSeed),
    }


def make_oracle(
    dt: float,
    cfg: OracleConfig,
    model: Any = None,
    sea: Any = None,
    ship: Any = None,
    seed: Any = 1,
    channels: tuple[int, ...] = (0, 1, 2),
    platform: Any = None,
    physics_hz: float | None = None,
    scenario: Any = None,
    world: Any = None,
) -> OraclePredictor:
    """The oracle of ``model`` (else wave_sim's deck target for sea/ship/seed or the step ``scenario``).

    ``platform`` (WavePlatformLimits) reads the deck through a replica of wave_sim's wave platform
    at ``physics_hz`` (default OracleWorld's), as the simulator applies it; without it the oracle
    forecasts the target itself (offline records made of the model alone). The node passes its
    parameter groups (:func:`oracle_sections`) as ``sea``, ``ship``, ``platform``, ``world``,
    ``scenario`` and ``seed``.
    """
    if isinstance(seed, OracleSeed):  # as its node's parameter groups give them
        seed = seed.seed
    if world is not None:
        physics_hz = world.physics_hz
    step = scenario is not None and scenario.scenario == 'step'
    if model is None:
        model = (
            build_step_target(scenario.step_height_m, scenario.step_time_s)
            if step and scenario
            else build_deck_model(sea, ship, seed)
        )
    elif step:
        raise ConfigError(
            "oracle: scenario 'step' builds its own deck target; do not pass model= as well"
        )
    replica = None
    if platform is not None:
        hz = OracleWorld().physics_hz if physics_hz is None else float(physics_hz)
        replica = build_platform_replica(model, platform, hz)
    elif physics_hz is not None:
        raise ConfigError(
            'oracle: physics_hz without platform= (the wave platform limits) has no effect'
        )
    return OraclePredictor(dt, model, cfg, channels=channels, platform=replica)


#: The oracle's registration (entry point ``oracle`` of ``wavecomp.predictors``): a ready spec,
#: as a predictor that needs more than ``Cls(dt, config)`` gives one (docs/predictor_api.md).
ORACLE = PredictorSpec(
    OracleConfig,
    make_oracle,
    'ORACLE, simulation only: the seeded deck model read ahead (upper bound)',
    True,
    sections=oracle_sections,
    observes_truth=True,
    label='ORACLE (simulation only)',
    needs_model=True,
    extra_kwargs=(
        'model',
        'sea',
        'ship',
        'seed',
        'channels',
        'platform',
        'physics_hz',
        'scenario',
        'world',
    ),
)


def main(args: list[str] | None = None) -> int:
    """Console script ``oracle_node``: the simulator's future deck motion (simulation only)."""
    from wave_predictor.nodes import run_predictor_node  # lazy: rclpy for the node only

    return run_predictor_node('oracle', args)
