"""ROS 2 wrapper of the compensation controller: /deck/pose_predicted in, /stewart/leg_command out.

Per received nav_msgs/Path (stamp t = the tick it answers) exactly one
trajectory_msgs/JointTrajectory is published, stamped t:

- out-of-order or already-answered stamp (t <= the last command's stamp): rejected, nothing
  published (lockstep already has its answer);
- a pose beyond the physical plausibility bounds (``max_abs_position_m`` on |x|, |y|, |z|,
  ``max_abs_angle_rad`` on |roll|, |pitch|, every pose of the Path): rejected ``out_of_range``,
  nothing published and the stamp *not* taken as answered, so the predictor's own Path with the
  same stamp is still answered (issue 20: any process on the domain can publish a Path, and rclpy
  does not say which publisher a sample came from; a stranger's Path must not take the tick);
- invalid Path (empty, too long, wrong frame, non-finite, pose stamps not strictly increasing)
  or stale (node clock - t > stale_timeout_s): rejected and answered with ``hold()``;
- otherwise the deck pose at t + τ is linearly interpolated from the Path (the last pose if τ is
  beyond the horizon, counted) and answered with ``command()``.

A timer on the node clock (sim time under lockstep) answers with ``hold()`` / neutral return,
stamped now, only when no valid input has been seen for stale_timeout_s *and* no command was
published during the last control period. In lockstep no sim time passes without a tick, so it
acts only when the predictor is dead (wave_sim then steps on its deadline-miss timeout) or in
realtime mode; it can never answer a tick twice because every command stamp is strictly newer
than the previous one. /stewart/joint_states only feeds monitoring (FK of the measured legs,
tracking error on /diagnostics), never the command law, so lockstep runs stay deterministic.
"""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from stewart_controller.compensation import (
    CompensationController,
    ControllerConfig,
    LegCommand,
    sample_trajectory,
)
from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import forward_kinematics, jacobian_condition
from wavecomp_common.config import ConfigError, param, validate
from wavecomp_common.contract import (
    DECK_POSE_PREDICTED,
    FILTER_DELAY,
    FILTER_DELAY_QOS,
    FRAME_DECK,
    FRAME_WORLD,
    JOINT_STATES,
    LEG_COMMAND,
    LEG_NAMES,
    REJECT_OUT_OF_RANGE,
)
from wavecomp_common.diagnostics import DiagnosticsPublisher, Rejections
from wavecomp_common.filter_delay import DelayChange, parse_status, scheduled_delay_s
from wavecomp_common.node_main import run_node
from wavecomp_common.pose_bounds import PoseBounds
from wavecomp_common.ros_params import declare_config
from wavecomp_common.time_utils import ns_to_s, ns_to_stamp, s_to_ns, stamp_to_ns
from wavecomp_common.transport import QosWatch

#: Paths longer than this are rejected ('too_long'): 100 000 poses is over 30 min at 50 Hz.
MAX_PATH_POSES = 100_000
#: Poses on either side of t + τ converted for interpolation (enough for np.gradient).
_WINDOW = 3


@dataclass(frozen=True)
class NodeConfig(PoseBounds):
    """Node-level parameters (no prefix); the forecast plausibility bounds of every chain node."""

    control_dt_s: float = param(0.02, 0.001, 1.0, 's', 'control period: one command per tick')
    diagnostics_period_s: float = param(1.0, 0.05, 60.0, 's', 'period of /diagnostics (node clock)')
    fk_monitor_period_s: float = param(
        0.2,
        0.0,
        60.0,
        's',
        'stamp period of the FK check of /stewart/joint_states (0 = every message)',
    )

    def __post_init__(self) -> None:
        validate(self)

    def path_out_of_range(self, raw: np.ndarray) -> str:
        """Why poses ``raw`` (N, 7) [x y z qx qy qz qw] (finite, non-zero quaternions) are
        implausible ('' = all plausible); roll and pitch as :func:`wavecomp_common.pose.rpy_from_quat`."""
        pos = np.abs(raw[:, :3])
        if np.any(pos > self.max_abs_position_m):
            i = int(np.flatnonzero(np.any(pos > self.max_abs_position_m, axis=1))[0])
            return (
                f'poses[{i}] position {raw[i, :3].tolist()} m beyond +-{self.max_abs_position_m} m'
            )
        q = raw[:, 3:] / np.linalg.norm(raw[:, 3:], axis=1, keepdims=True)
        x, y, z, w = q.T
        roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
        bad = (np.abs(roll) > self.max_abs_angle_rad) | (np.abs(pitch) > self.max_abs_angle_rad)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            return (
                f'poses[{i}] roll, pitch [{roll[i]:.6g}, {pitch[i]:.6g}] rad beyond '
                f'+-{self.max_abs_angle_rad} rad'
            )
        return ''


class StewartControllerNode(Node):
    """Stewart compensation controller node ('stewart_controller')."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('stewart_controller', **kwargs)
        try:
            self.geom = declare_config(self, StewartGeometry, 'geometry.')
            self.cfg = declare_config(self, ControllerConfig, 'controller.')
            self.node_cfg = declare_config(self, NodeConfig, '')
        except (
            ParameterException
        ) as exc:  # rclpy's descriptor range/type check (names the parameter)
            raise ConfigError(str(exc)) from None
        dt = self.node_cfg.control_dt_s
        if self.cfg.stale_timeout_s < 2.0 * dt:
            msg = (
                f'controller.stale_timeout_s: {self.cfg.stale_timeout_s} s is shorter than two control '
                f'periods; allowed [{2.0 * dt}, 10.0] s (control_dt_s = {dt} s)'
            )
            raise ConfigError(msg)
        self.controller = CompensationController(self.geom, self.cfg, dt)
        self._dt_ns = s_to_ns(dt)
        self._tau_ns = s_to_ns(self.controller.lead_time_s)
        self._stale_ns = s_to_ns(self.cfg.stale_timeout_s)
        self._last_cmd_ns: int | None = None  # stamp of the last published command
        self._last_alive_ns: int | None = None  # stamp of the last valid Path (answered or not)
        self._start_ns: int | None = None  # first non-zero node-clock reading
        self._last_cmd: LegCommand | None = None
        self._last_q_target: np.ndarray | None = None  # target pose of the last tracking command
        self.counts: Counter[str] = Counter()
        self.rejections = Rejections(self)
        self._fk_q = self.geom.neutral_pose
        self._next_fk_ns: int | None = None  # stamp of the next FK monitoring check
        self._fk = {
            'iterations_last': 0,
            'iterations_max': 0,
            'cond': float('nan'),
            'residual_m': float('nan'),
            'tracking_error_max_m': float('nan'),
            'tracking_error_rms_m': float('nan'),
        }
        self._diag_prev: Counter[str] = Counter()
        self.qos_watch = qw = QosWatch(self)
        self._pub = qw.publisher(JointTrajectory, LEG_COMMAND)
        self._diag = DiagnosticsPublisher(self)
        qw.subscription(Path, DECK_POSE_PREDICTED, self._on_path)
        qw.subscription(JointState, JOINT_STATES, self._on_joint_states)
        # announced filter redesigns (wavecomp_common.filter_delay): the lead time follows them
        self._delay_events: dict[int, list[DelayChange]] = {}
        self.create_subscription(
            DiagnosticArray, FILTER_DELAY, self._on_filter_delay, FILTER_DELAY_QOS
        )
        self._stale_timer = self.create_timer(dt, self._on_stale_timer)
        self.create_timer(self.node_cfg.diagnostics_period_s, self._on_diagnostics)
        qw.watch_matches(self._on_diagnostics)  # until the first input
        self.get_logger().info(
            f'lead time {self.controller.lead_time_s:.3f} s, control period {dt} s, '
            f'stale timeout {self.cfg.stale_timeout_s} s, neutral return after {self.cfg.neutral_return_after_s} s'
        )

    # -- input -------------------------------------------------------------------------------

    def _parse_path(self, msg: Path) -> tuple[str, str, np.ndarray, np.ndarray]:
        """(reason, detail, times rel. to header [s] (N,), raw [x y z qx qy qz qw] (N, 7)); reason '' = valid."""
        empty = np.empty(0), np.empty((0, 7))
        n = len(msg.poses)
        if n == 0:
            return ('empty', 'Path has no poses', *empty)
        if n > MAX_PATH_POSES:
            return ('too_long', f'{n} poses > {MAX_PATH_POSES}', *empty)
        if msg.header.frame_id != FRAME_WORLD:
            return (
                'wrong_frame',
                f'header.frame_id {msg.header.frame_id!r} != {FRAME_WORLD!r}',
                *empty,
            )
        stamps = np.empty(n, dtype=np.int64)
        raw = np.empty((n, 7))
        for i, ps in enumerate(msg.poses):
            if ps.header.frame_id not in ('', FRAME_WORLD):
                return ('wrong_frame', f'poses[{i}].header.frame_id {ps.header.frame_id!r}', *empty)
            p, o = ps.pose.position, ps.pose.orientation
            raw[i] = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
            stamps[i] = stamp_to_ns(ps.header.stamp)
        if not np.all(np.isfinite(raw)) or np.any(np.linalg.norm(raw[:, 3:], axis=1) < 1e-9):
            return ('non_finite', 'non-finite position or invalid quaternion', *empty)
        implausible = self.node_cfg.path_out_of_range(raw)
        if implausible:
            return (REJECT_OUT_OF_RANGE, implausible, *empty)
        if n > 1 and np.any(np.diff(stamps) <= 0):
            return ('stamps_not_increasing', 'pose stamps must increase strictly', *empty)
        t_rel = (stamps - stamp_to_ns(msg.header.stamp)).astype(float) * 1e-9
        return '', '', t_rel, raw

    def _sample(self, t_rel: np.ndarray, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Deck pose and rate at τ after the header stamp, from a few poses around it."""
        tau = self._tau_ns * 1e-9
        j = int(np.searchsorted(t_rel, tau))
        lo, hi = max(0, j - _WINDOW), min(len(t_rel), j + _WINDOW)
        win = raw[lo:hi]
        rpy = Rotation.from_quat(win[:, 3:]).as_euler('xyz')
        smp = sample_trajectory(t_rel[lo:hi], np.hstack([win[:, :3], rpy]), tau)
        if tau > t_rel[-1]:
            self.counts['beyond_horizon'] += 1
        elif tau < t_rel[0]:
            self.counts['before_path'] += 1
        return smp.pose, smp.velocity

    def _on_filter_delay(self, msg: DiagnosticArray) -> None:
        """Take announced filter-delay changes; one that is already in force is late (counted)."""
        for st in msg.status:
            ev = parse_status(st)
            if ev is None:
                self.rejections.reject('filter_delay_invalid', f'status {st.name!r}')
                continue
            if self._last_cmd_ns is not None and s_to_ns(ev.t_start_s) <= self._last_cmd_ns:
                self.counts['filter_delay_late'] += 1
                self.get_logger().warning(
                    f'filter delay change arrived late (applied from now on): {st.message}'
                )
            self._delay_events.setdefault(ev.channel, []).append(ev)
            self.counts['filter_delay_changes'] += 1

    def lead_time_at_s(self, t_s: float) -> float:
        """τ for a forecast stamped ``t_s``: the configured parts with the filter delay as scheduled.

        The filter delay is the mean over heave, roll and pitch of each channel's scheduled delay
        (one τ samples the whole pose; the channels' delays differ by milliseconds).
        """
        base = self.cfg.filter_delay_s
        if not self._delay_events:
            return self.controller.lead_time_s
        fd = (
            sum(scheduled_delay_s(base, self._delay_events.get(c, ()), t_s) for c in range(3)) / 3.0
        )
        return self.controller.lead_time_s - base + fd

    def _on_path(self, msg: Path) -> None:
        self.qos_watch.stop_watching_matches()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._delay_events:
            self._tau_ns = s_to_ns(self.lead_time_at_s(ns_to_s(stamp_ns)))
        answered = self._last_cmd_ns is not None and stamp_ns <= self._last_cmd_ns
        reason, detail, t_rel, raw = self._parse_path(msg)
        if answered:
            if not reason:  # valid input: the predictor is alive even if this tick is taken
                self._last_alive_ns = max(self._last_alive_ns or stamp_ns, stamp_ns)
            kind = 'duplicate_stamp' if stamp_ns == self._last_cmd_ns else 'out_of_order'
            self.rejections.reject(
                kind, f'stamp {stamp_ns} ns <= last command {self._last_cmd_ns} ns'
            )
            return
        if reason == REJECT_OUT_OF_RANGE:  # unanswered: the predictor's Path is still answered
            self.rejections.reject(reason, f'stamp {stamp_ns} ns: {detail}')
            return
        now_ns = self.get_clock().now().nanoseconds
        if not reason and now_ns > 0 and now_ns - stamp_ns > self._stale_ns:
            reason, detail = (
                'stale',
                f'stamp {stamp_ns} ns is {(now_ns - stamp_ns) * 1e-9:.3f} s old',
            )
        t_s = ns_to_s(stamp_ns)
        if reason:
            self.rejections.reject(reason, detail)
            cmd = self.controller.hold(t_s)
        else:
            self._last_alive_ns = stamp_ns
            try:
                pose, vel = self._sample(t_rel, raw)
                cmd = self.controller.command(t_s, pose, vel)
            except (
                ValueError,
                np.linalg.LinAlgError,
            ) as exc:  # defensive: never leave a tick unanswered
                self.rejections.reject('internal_error', repr(exc))
                cmd = self.controller.hold(t_s)
        self._publish(cmd, stamp_ns)

    def _on_stale_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns <= 0:
            return  # sim time not started yet
        if self._start_ns is None:
            self._start_ns = now_ns
        ref = self._last_alive_ns if self._last_alive_ns is not None else self._start_ns
        if now_ns - ref < self._stale_ns:
            return
        if self._last_cmd_ns is not None and now_ns - self._last_cmd_ns < self._dt_ns:
            return  # this control period is already answered
        self.counts['stale_timer_commands'] += 1
        self._publish(self.controller.hold(ns_to_s(now_ns)), now_ns)

    def _on_joint_states(self, msg: JointState) -> None:
        """Monitoring only: FK of the measured legs and the tracking error of the last command."""
        index = {name: i for i, name in enumerate(msg.name)}
        if any(n not in index for n in LEG_NAMES) or len(msg.position) < len(msg.name):
            self.rejections.reject(
                'joint_states_names', f'need {", ".join(LEG_NAMES)}, got {list(msg.name)}'
            )
            return
        lengths = np.array([msg.position[index[n]] for n in LEG_NAMES], dtype=float)
        if not np.all(np.isfinite(lengths)):
            self.rejections.reject('joint_states_non_finite', str(lengths.tolist()))
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._next_fk_ns is not None and stamp_ns < self._next_fk_ns:
            return  # monitoring is rate-limited; the command law never uses joint states
        self._next_fk_ns = stamp_ns + int(round(self.node_cfg.fk_monitor_period_s * 1e9))
        fk = forward_kinematics(
            self.geom, lengths, self._fk_q, tol=1e-10, max_iter=20, cond_max=self.cfg.cond_max
        )
        self.counts['fk_solves'] += 1
        self._fk['cond'], self._fk['residual_m'] = fk.cond, fk.residual
        if fk.converged:
            self._fk_q = fk.q
            self._fk['iterations_last'] = fk.iterations
            self._fk['iterations_max'] = max(self._fk['iterations_max'], fk.iterations)
        else:
            self.counts[f'fk_{fk.reason}'] += 1
            self._fk_q = self.geom.neutral_pose
        if self._last_cmd is not None:
            err = lengths - self._last_cmd.lengths
            self._fk['tracking_error_max_m'] = float(np.max(np.abs(err)))
            self._fk['tracking_error_rms_m'] = float(np.sqrt(np.mean(err**2)))

    # -- output ------------------------------------------------------------------------------

    def _publish(self, cmd: LegCommand, stamp_ns: int) -> None:
        if self._last_cmd_ns is not None and stamp_ns - self._last_cmd_ns < self._dt_ns:
            self.counts['short_tick_intervals'] += 1  # commands closer than control_dt_s
        msg = JointTrajectory()
        ns_to_stamp(stamp_ns, msg.header.stamp)
        msg.header.frame_id = FRAME_DECK
        msg.joint_names = list(LEG_NAMES)
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in cmd.lengths]
        pt.velocities = [float(x) for x in cmd.velocities]
        pt.time_from_start = Duration(sec=0, nanosec=0)
        msg.points = [pt]
        self._pub.publish(msg)
        self._last_cmd_ns = stamp_ns
        self._last_cmd = cmd
        if cmd.mode == 'track':
            self._last_q_target = cmd.q_target
        self.counts['commands_published'] += 1
        self.counts[f'mode_{cmd.mode}'] += 1

    def _on_diagnostics(self) -> None:
        c = self.controller.counts
        values: dict[str, object] = {
            'lead_time_s': self.controller.lead_time_s,
            'lead_time_now_s': self._tau_ns * 1e-9,
            'control_dt_s': self.node_cfg.control_dt_s,
            'mode': self._last_cmd.mode if self._last_cmd is not None else 'none',
            'rejections': self.rejections.total,
            'qos_reliability': self.qos_watch.config.qos_reliability,
            'incompatible_qos': self.qos_watch.incompatible_total,
        }
        for key in (
            'commands_published',
            'stale_timer_commands',
            'beyond_horizon',
            'before_path',
            'short_tick_intervals',
            'fk_solves',
            'fk_singular',
            'fk_not_converged',
        ):
            values[key] = self.counts[key]
        for key in ('commands', 'holds', 'neutral_returns', 'projections', 'invalid_input'):
            values[f'controller_{key}'] = c[key]
        for key in sorted(k for k in c if k.startswith('limit_')):
            values[key] = c[key]
        values.update(self.rejections.diagnostic_values())
        values.update(self.qos_watch.matched_values())
        q = self._last_q_target
        values['cond_command'] = jacobian_condition(self.geom, q) if q is not None else math.nan
        for key, v in self._fk.items():
            values[f'fk_{key}' if not key.startswith('tracking') else key] = v
        now = Counter(
            {
                'rej': self.rejections.total,
                'proj': c['projections'],
                'hold': c['holds'] + c['neutral_returns'],
                'lim': sum(c[k] for k in c if k.startswith('limit_')),
            }
        )
        delta = now - self._diag_prev
        self._diag_prev = now
        problems = []
        if values['mode'] in ('hold', 'neutral_return'):
            problems.append(f'input lost: {values["mode"]}')
        if delta['rej']:
            problems.append(f'{delta["rej"]} rejected inputs')
        if delta['proj']:
            problems.append(f'{delta["proj"]} projections')
        if delta['lim']:
            problems.append(f'{delta["lim"]} limited commands')
        self._diag.publish(values, level=1 if problems else 0, message='; '.join(problems) or 'ok')


def main(args: list[str] | None = None) -> int:
    """Console entry point ``stewart_controller_node``."""
    return run_node(StewartControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
