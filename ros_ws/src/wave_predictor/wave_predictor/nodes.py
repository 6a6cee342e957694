"""ROS 2 predictor nodes: /deck/pose_filtered (PoseStamped) -> /deck/pose_predicted (nav_msgs/Path).

One class, :class:`PredictorNode`, parametrised by the predictor name; every executable
(``fft_kalman_node``, ``ar_node``, ``ar_short_node``, ``persistence_node``, wave_sim's
``oracle_node``, ``python -m wave_predictor --predictor NAME`` for any plugin) runs a node named
``wave_predictor`` with the same topics, QoS and common parameters, so the orchestrator swaps
predictors by executable name and nothing else in the graph changes (DESIGN.md §4).

Per accepted input stamped t (lockstep, DESIGN.md §5) exactly ONE Path is published:
``header.stamp = t``, frame ``world``; ``poses[i]`` (frame ``world``) stamped ``t + i·path_dt_s``,
i = 0..round(horizon_s/path_dt_s), with the predicted heave/roll/pitch and the x, y, yaw of the
newest input (the predictors model the wave-frequency motions only).

Input checks (counted by reason on /diagnostics, logged throttled, predictor state untouched):

* ``out_of_order`` / ``duplicate`` stamp (<= the last handled one): nothing is published (that
  tick was already answered);
* ``out_of_range``: a finite pose beyond the plausibility bounds ``max_abs_position_m`` (|x|,
  |y|, |z|) or ``max_abs_angle_rad`` (|roll|, |pitch|): nothing is published and the stamp is
  *not* taken as handled, so the filter's sample with the same stamp is still accepted (issue 20:
  any process on the domain can publish here, and rclpy does not say which publisher a sample
  came from; a stranger's sample must not take the tick);
* ``nan`` / ``inf`` / ``zero_quaternion`` with a newer stamp (the filter answers an invalid or
  frozen measurement with an all-NaN sample): the predictor *coasts*: the Path at that stamp is
  the open-loop forecast of the current model from the last good sample, for up to
  ``coast_limit_s`` after it (a harmonic model keeps following the waves through a short sensor
  outage). After that, or before the first good sample, the tick is answered with an *empty*
  Path: no forecast, on which the controller holds and later returns to neutral. Either way
  the lockstep tick is answered.
* A gap longer than ``gap_reset_s`` since the last good sample re-initialises the predictor
  (``gap_resets``; said on /diagnostics at once).

Predictor faults (issue 16: the node never trusts the predictor it runs): an exception in
``update``, ``predict``, ``stats`` or ``healthy``, or a forecast that is not (n, 3) and finite,
is caught and counted (``predictor_faults``, ``predictor_fault_first`` / ``_last`` on
/diagnostics, level ERROR for the period; the orchestrator puts them in metrics.json and ends the
run with exit 4). A failed ``update`` is answered as invalid input (coast, then empty Paths); a
failed forecast with an empty Path. The lockstep tick is always answered, and the controller
holds on an empty Path, so no fault of a predictor can move the legs outside their limits.

Parameters: the node's (:class:`PredictorNodeConfig`: ``horizon_s``, ``path_dt_s``,
``sample_dt_s``, ``gap_reset_s``, ``coast_limit_s``, ``fusion_alpha``, ``max_abs_position_m``,
``max_abs_angle_rad``, ``diagnostics_period_s``) and the chosen predictor's config
fields, unprefixed (``window_s``, ``n_harmonics``, ... for fft_kalman; ``order_s``, ``memory_s``,
... for ar), plus the parameter groups its spec names (``PredictorSpec.sections``, prefixed):
wave_sim's oracle adds, under the simulator's own names, what it mirrors of the simulator
(``sea.*``, ``ship.*``, ``wave_platform.*``, ``world.physics_hz``, ``sim.*``, ``seed``), and a
spec with ``observes_truth`` makes the node subscribe /deck/pose_true as well.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from scipy.spatial.transform import Rotation

from wave_predictor.base import Predictor, PredictorError
from wave_predictor.registry import (
    PredictorNodeConfig,
    node_predictor,
    predictor_names,
    predictor_spec,
)
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import (
    DECK_POSE_FILTERED,
    DECK_POSE_PREDICTED,
    DECK_POSE_TRUE,
    FRAME_WORLD,
    REJECT_OUT_OF_RANGE,
)
from wavecomp_common.diagnostics import DiagnosticsPublisher, Rejections
from wavecomp_common.node_main import run_node
from wavecomp_common.pose import DOF_NAMES, hrp_of, pose_defect, pose_to_vector
from wavecomp_common.ros_params import declare_config
from wavecomp_common.time_utils import NS, ns_to_stamp, stamp_to_ns
from wavecomp_common.transport import QosWatch

NODE_NAME = 'wave_predictor'
#: after the first predictor fault, log every this-many-th (all are counted)
FAULT_LOG_EVERY = 100


def _declare(node: Node, cls: type, prefix: str = '') -> Any:
    """declare_config, with rclpy's own range/type refusals turned into a ConfigError."""
    try:
        return declare_config(node, cls, prefix)
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        raise ConfigError(str(exc)) from None


class PredictorNode(Node):
    """Deck-motion predictor node (name ``wave_predictor``) running the registered ``predictor``."""

    def __init__(self, predictor: str = 'fft_kalman', **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        spec = predictor_spec(predictor)  # built-in or plugin (ConfigError/PluginError: exit 2)
        if not spec.node:
            known = ', '.join(predictor_names())
            msg = f'unknown predictor node {predictor!r}; known: {known}'
            raise ConfigError(msg)
        self.predictor_name = predictor
        self.cfg = _declare(self, PredictorNodeConfig)
        pcfg = _declare(self, spec.config_cls)
        # the spec's extra parameter groups (the oracle: what it mirrors of the simulator)
        extra: dict[str, Any] = {
            kw: _declare(self, cls, prefix)
            for kw, (prefix, cls) in (spec.sections() if spec.sections else {}).items()
        }
        self.predictor: Predictor
        self.predictor, self.predictor_config = node_predictor(predictor, self.cfg, pcfg, **extra)

        n = self.cfg.n_poses
        self._offsets_s = np.arange(n) * self.cfg.path_dt_s  # (n,) horizons [s]
        self._offsets_ns = np.round(self._offsets_s * NS).astype(np.int64)
        self._path = Path()
        self._path.header.frame_id = FRAME_WORLD
        self._path.poses = [PoseStamped() for _ in range(n)]
        for ps in self._path.poses:
            ps.header.frame_id = FRAME_WORLD

        self.rejections = Rejections(self)
        self.accepted = 0
        self.published = 0
        self.coasted = 0  # ticks answered by an open-loop forecast
        self.empty_paths = 0
        self._gave_up = False  # empty Paths are being published for this outage
        self.gap_resets = 0
        self.truth_samples = 0
        self._cost_us = 0.0
        self._last_ns: int | None = None  # last handled stamp (accepted or answered)
        self._good_ns: int | None = None  # last accepted stamp (the predictor's t_last)
        self._xy_yaw = np.zeros(3)  # x, y, yaw of the newest good input
        self._rej_at_last_diag = 0
        self._event = ''
        self.predictor_faults = 0  # exceptions / malformed forecasts of the predictor (_fault)
        self._fault_first = ''
        self._fault_last = ''
        self._faults_at_last_diag = 0

        self.qos_watch = qw = QosWatch(self)
        self.pub = qw.publisher(Path, DECK_POSE_PREDICTED)
        self.sub = qw.subscription(PoseStamped, DECK_POSE_FILTERED, self._on_pose)
        self.spec = spec
        if spec.observes_truth:
            self.sub_true = qw.subscription(PoseStamped, DECK_POSE_TRUE, self._on_truth)
        self.diag = DiagnosticsPublisher(self, hardware_id=NODE_NAME)
        self.diag_timer = self.create_timer(
            self.cfg.diagnostics_period_s, self._publish_diagnostics
        )
        qw.watch_matches(self._publish_diagnostics)  # until the first input
        label = f' [{spec.label}]' if spec.label else ''
        self.get_logger().info(
            f'{NODE_NAME}: predictor {predictor}{label}, horizon {self.cfg.horizon_s} s, '
            f'{n} poses every {self.cfg.path_dt_s} s, nominal input period {self.cfg.sample_dt_s} s, '
            f'gap reset {self.cfg.gap_reset_s} s'
        )

    # ---------------------------------------------------------------- input
    @staticmethod
    def _t_s(t_ns: int) -> float:
        """Stamp -> predictor time [s]: absolute (sim) time, which the oracle's model needs; the
        other predictors only use differences (float64 keeps 0.3 µs at wall-clock epochs)."""
        return t_ns / NS

    def _on_pose(self, msg: PoseStamped) -> None:
        self.qos_watch.stop_watching_matches()
        t_ns = stamp_to_ns(msg.header.stamp)
        verdict = self.rejections.screen(t_ns, self._last_ns, msg.pose)
        if verdict == 'hold':
            self._answer_from_state(t_ns)
        if verdict:
            return
        v6 = pose_to_vector(msg.pose)
        implausible = self.cfg.out_of_range(v6)
        if implausible:  # not answered, stamp not handled: the filter's sample is still taken
            self.rejections.reject(REJECT_OUT_OF_RANGE, f'stamp {t_ns} ns: {implausible}')
            return
        if self._good_ns is not None and (t_ns - self._good_ns) / NS > self.cfg.gap_reset_s:
            gap = (t_ns - self._good_ns) / NS
            self.predictor.reset()
            self.gap_resets += 1
            self._event = f're-initialised after an input gap of {gap:.3f} s (> gap_reset_s {self.cfg.gap_reset_s} s)'
            self.get_logger().warning(self._event)
            self._publish_diagnostics()
        w0 = time.perf_counter()
        try:
            self.predictor.update(self._t_s(t_ns), hrp_of(v6))
        except Exception as exc:  # noqa: BLE001 - a predictor's bug is counted, never a crash
            self._fault('update', exc)
            self._answer_from_state(t_ns)
            return
        hrp = self._forecast(self._offsets_s)
        self._cost_us += 0.02 * ((time.perf_counter() - w0) * 1e6 - self._cost_us)
        self._xy_yaw = np.array([v6[0], v6[1], v6[5]])
        # the sample was taken, the forecast failed: no forecast (the controller holds)
        if hrp is None:
            self._last_ns = self._good_ns = t_ns
            self._publish_empty(t_ns, quiet=True)
            return
        self._last_ns = self._good_ns = t_ns
        self._gave_up = False
        self.accepted += 1
        self._publish(t_ns, hrp)

    def _forecast(self, horizons_s: np.ndarray) -> np.ndarray | None:
        """``predictor.predict(horizons_s)`` checked: (n, 3) finite [m, rad, rad]; else None, the
        fault counted (:meth:`_fault`)."""
        try:
            hrp = np.asarray(self.predictor.predict(horizons_s), dtype=float)
        except Exception as exc:  # noqa: BLE001 - a predictor's bug is counted, never a crash
            self._fault('predict', exc)
            return None
        want = (len(horizons_s), 3)
        if hrp.shape != want:
            self._fault('predict', PredictorError(f'returned shape {hrp.shape}, expected {want}'))
            return None
        if not np.all(np.isfinite(hrp)):
            self._fault('predict', PredictorError('returned non-finite forecasts'))
            return None
        return hrp

    def _guarded(self, where: str, fn: Callable[[], Any], fallback: Any) -> Any:
        """``fn()``, or ``fallback`` with the fault counted if it raises."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - a predictor's bug is counted, never a crash
            self._fault(where, exc)
            return fallback

    def _healthy(self) -> bool:
        return bool(self._guarded('healthy', lambda: self.predictor.healthy, False))

    def _fault(self, where: str, exc: BaseException) -> None:
        """An exception in the predictor's ``update``/``predict`` (or a malformed forecast): counted
        (``predictor_faults`` on /diagnostics, the first and the last one as text), logged (the
        first, then every FAULT_LOG_EVERY-th), and the tick answered as for invalid input."""
        self.predictor_faults += 1
        text = f'{self.predictor_name}.{where}: {type(exc).__name__}: {exc}'
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:  # where it was raised (a wrapper's update may run the plugin's predict)
            text += f' (in {tb[-1].name}, {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})'
        self._fault_last = text
        if not self._fault_first:
            self._fault_first = text
        if self.predictor_faults == 1 or self.predictor_faults % FAULT_LOG_EVERY == 0:
            self.get_logger().error(
                f'predictor fault #{self.predictor_faults} ({text}); answering by coasting or '
                'with empty Paths (the controller holds)'
            )
        if self.predictor_faults == 1:  # said at once: the orchestrator sees even a last-second one
            self._publish_diagnostics()

    def _answer_from_state(self, t_ns: int) -> None:
        """Answer a rejected newer sample: coast on the model, or an empty Path (see the module doc)."""
        self._last_ns = t_ns
        ahead = None if self._good_ns is None else (t_ns - self._good_ns) / NS
        if ahead is None or self.predictor.t_last is None or ahead > self.cfg.coast_limit_s:
            self._publish_empty(t_ns)
            return
        hrp = self._forecast(ahead + self._offsets_s)
        if hrp is None:
            self._publish_empty(t_ns, quiet=True)
            return
        self.coasted += 1
        self._publish(t_ns, hrp)

    def _publish_empty(self, t_ns: int, quiet: bool = False) -> None:
        """An empty Path stamped t_ns: 'no forecast' (the controller holds on it). ``quiet``: the
        cause (a predictor fault) has been logged already."""
        if not self._gave_up and not quiet:  # once per outage
            self._gave_up = True
            self.get_logger().warning(
                'no valid input '
                + (
                    'yet'
                    if self._good_ns is None
                    else f'for more than coast_limit_s {self.cfg.coast_limit_s} s'
                )
                + ': answering with empty Paths (no forecast)'
            )
        msg = Path()
        msg.header.frame_id = FRAME_WORLD
        ns_to_stamp(t_ns, msg.header.stamp)
        self.pub.publish(msg)
        self.empty_paths += 1
        self.published += 1

    def _on_truth(self, msg: PoseStamped) -> None:
        """Oracle only: /deck/pose_true sets the model-offset correction."""
        if pose_defect(msg.pose) is not None:
            self.rejections.reject('truth_invalid', f'stamp {stamp_to_ns(msg.header.stamp)} ns')
            return
        t_ns = stamp_to_ns(msg.header.stamp)
        self.predictor.observe_truth(self._t_s(t_ns), hrp_of(pose_to_vector(msg.pose)))  # type: ignore[attr-defined]
        self.truth_samples += 1

    # ---------------------------------------------------------------- output
    def _publish(self, t_ns: int, hrp: np.ndarray) -> None:
        """One Path stamped t_ns: (n, 3) heave/roll/pitch forecasts at t_ns + offsets."""
        x, y, yaw = self._xy_yaw
        n = hrp.shape[0]
        quats = Rotation.from_euler(
            'xyz', np.column_stack([hrp[:, 1], hrp[:, 2], np.full(n, yaw)])
        ).as_quat()
        path = self._path
        ns_to_stamp(t_ns, path.header.stamp)
        for i, ps in enumerate(path.poses):
            ns_to_stamp(t_ns + int(self._offsets_ns[i]), ps.header.stamp)
            p, o = ps.pose.position, ps.pose.orientation
            p.x, p.y, p.z = float(x), float(y), float(hrp[i, 0])
            o.x, o.y, o.z, o.w = (float(q) for q in quats[i])
        self.pub.publish(path)
        self.published += 1

    # ---------------------------------------------------------------- diagnostics
    def diagnostics_values(self) -> dict[str, object]:
        """The key/values published on /diagnostics."""
        st = self._guarded('stats', self.predictor.stats, {})
        vals: dict[str, object] = {
            'predictor': self.predictor_name,
            'healthy': self._healthy(),
            'predictor_faults': self.predictor_faults,
            'accepted': self.accepted,
            'published': self.published,
            'coasted_outputs': self.coasted,
            'empty_paths': self.empty_paths,
            'rejected_total': self.rejections.total,
            'gap_resets': self.gap_resets,
            'qos_reliability': self.qos_watch.config.qos_reliability,
            'incompatible_qos': self.qos_watch.incompatible_total,
            'horizon_s': self.cfg.horizon_s,
            'path_poses': self.cfg.n_poses,
            'cost_us_per_sample': f'{self._cost_us:.1f}',
        }
        vals.update(self.rejections.diagnostic_values())
        vals.update(self.qos_watch.matched_values())
        freqs = st.get('frequencies_hz')
        if freqs is not None:
            for name, fc in zip(DOF_NAMES, freqs):
                vals[f'frequencies_hz.{name}'] = ','.join(f'{f:.4f}' for f in fc)
        weights = st.get('filter_weights')
        if (
            weights is not None
        ):  # fft_kalman: per DOF, the dominant filter at each reference horizon
            for c, name in enumerate(DOF_NAMES[: len(next(iter(weights.values()), []))]):
                vals[f'filter_weights.{name}'] = ' '.join(
                    f'{h}:' + '/'.join(f'{w:.2f}' for w in per_ch[c])
                    for h, per_ch in weights.items()
                )
        mix = st.get('mix_weights')
        if mix is not None:  # ar_short's SkillMix: each member's weight per DOF, longest first
            for c, name in enumerate(DOF_NAMES[: len(mix[0])]):
                vals[f'mix_weights.{name}'] = '/'.join(f'{row[c]:.2f}' for row in mix)
        for key in (
            'n_identifications',
            'n_handovers',
            'n_gain_solves',
            'order',
            'decimation',
            'input_delay_s',
            'n_truth',
            'label',
        ):
            if key in st:
                vals[key] = st[key]
        if self.spec.observes_truth:
            vals['truth_samples'] = self.truth_samples
        if self.predictor_faults:
            vals['predictor_fault_first'] = self._fault_first
            vals['predictor_fault_last'] = self._fault_last
        if self._event:
            vals['last_event'] = self._event
        return vals

    def _publish_diagnostics(self) -> None:
        total = self.rejections.total
        new_rej = total > self._rej_at_last_diag
        self._rej_at_last_diag = total
        healthy = self._healthy()
        new_faults = self.predictor_faults - self._faults_at_last_diag
        self._faults_at_last_diag = self.predictor_faults
        level = 2 if new_faults else 1 if (new_rej or not healthy or self._event) else 0
        parts = []
        if new_faults:
            parts.append(f'{new_faults} predictor faults in the last period ({self._fault_last})')
        if self._event:
            parts.append(self._event)
        if not healthy:
            parts.append(
                'predictor not converged (fallback forecast)' if self.accepted else 'no input yet'
            )
        if new_rej:
            parts.append('rejected inputs in the last period')
        msg = '; '.join(parts) or 'ok'
        if self.spec.label:
            msg = f'{self.spec.label}: {msg}'
        self.diag.publish(self.diagnostics_values(), level=level, message=msg)
        self._event = ''


def run_predictor_node(name: str, args: list[str] | None = None) -> int:
    """Run the node of predictor ``name`` (built-in or plugin) until shutdown: its exit code."""
    return run_node(lambda: PredictorNode(name), args)


def fft_kalman_main(args: list[str] | None = None) -> int:
    """Console script ``fft_kalman_node``: the paper's adaptive FFT + Kalman predictor."""
    return run_predictor_node('fft_kalman', args)


def ar_main(args: list[str] | None = None) -> int:
    """Console script ``ar_node``: recursive least-squares AR(p)."""
    return run_predictor_node('ar', args)


def ar_short_main(args: list[str] | None = None) -> int:
    """Console script ``ar_short_node``: the RLS AR tuned for the control lead time."""
    return run_predictor_node('ar_short', args)


def persistence_main(args: list[str] | None = None) -> int:
    """Console script ``persistence_node``: no prediction (the newest sample)."""
    return run_predictor_node('persistence', args)


if __name__ == '__main__':
    sys.exit(fft_kalman_main())
