"""wave_sim node: owns sim time, steps PyBullet, publishes the sensors, applies leg commands.

Lockstep protocol (DESIGN.md §5): at control tick k the node publishes /clock = t_k and every
sensor topic stamped t_k, then waits for a /stewart/leg_command stamped exactly t_k (the filter,
predictor and controller each carry the input stamp). When it arrives, the command enters the
actuator model (transport delay + lag + limits) and physics advances to t_{k+1} in
``physics_hz / control_rate_hz`` sub-steps. A command that does not arrive within
``deadline_timeout_s`` of wall time is a deadline miss: counted, reported on /diagnostics, and
the last command is held. In ``realtime`` mode the node paces ticks to the wall clock and never
waits; it applies the newest command and measures sensor-stamp → command-received latency.

Commands are screened before the actuator model (issue 20; any process on the domain can publish
one): wrong joint names or point count (``malformed``), non-finite or wrongly sized values
(``invalid_values``), and lengths outside the stroke or a change since the last accepted command
faster than the leg speed limit (``out_of_limits``, :func:`wave_sim.actuator.command_violation`)
are refused: counted by reason (``rejected_<reason>``; ``commands_out_of_limits`` on /diagnostics
counts the last two, cumulatively), logged (the first of each reason, then every 100th), and the
legs hold the last accepted command. A refused command answers no tick: in lockstep the tick
still waits for a command within the limits (a stranger's command cannot take the tick from the
controller's), and after ``deadline_timeout_s`` it is a counted miss that holds.

Delays (logged once at start): the sensor delay is applied exactly, the measurement at t_k reads
the true deck at t_k − ``sensor.delay_s`` interpolated between physics-step samples of it (only
the one or two substeps the interpolation needs are read from PyBullet, see
:mod:`wave_sim.sensor`); the actuator transport delay is applied in whole physics steps
(:func:`wave_sim.actuator.applied_delay_s`, e.g. 0.15 s → 38 × 4 ms = 0.152 s). The controller's
lead time uses these applied values (``wave_bringup.graph.lead_time_parts``).
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics
from wave_sim.actuator import ActuatorConfig, LegActuators, command_violation
from wave_sim.faults import FaultConfig, SensorFaults
from wave_sim.latency import LatencyHistogram
from wave_sim.run_config import SimConfig, SimError, SimRunConfig  # noqa: F401 - re-exported
from wave_sim.sea import SeaConfig
from wave_sim.sensor import MotionSensor, SensorConfig
from wave_sim.ship import DeckMotionModel, ShipConfig
from wave_sim.wave_platform import HeaveStep, WavePlatformLimits, WavePlatformReference
from wave_sim.world import SimWorld, WorldConfig
from wavecomp_common import contract as c
from wavecomp_common.diagnostics import DiagnosticsPublisher, Rejections
from wavecomp_common.node_main import run_node
from wavecomp_common.pose import quat_from_rpy, rpy_from_quat
from wavecomp_common.ros_params import declare_config
from wavecomp_common.time_utils import NS, ns_to_stamp, stamp_to_ns
from wavecomp_common.transport import QosWatch


class WaveSimNode(Node):
    """The co-simulation: sea → ship → 3-DOF wave platform → Stewart platform, in PyBullet."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('wave_sim', **kwargs)
        self.sim = declare_config(self, SimConfig, 'sim.')
        self.sea = declare_config(self, SeaConfig, 'sea.')
        self.ship = declare_config(self, ShipConfig, 'ship.')
        self.sensor_cfg = declare_config(self, SensorConfig, 'sensor.')
        self.actuator_cfg = declare_config(self, ActuatorConfig, 'actuator.')
        self.world_cfg = declare_config(self, WorldConfig, 'world.')
        self.geometry = declare_config(self, StewartGeometry, 'geometry.')
        self.limits = declare_config(self, WavePlatformLimits, 'wave_platform.')
        self.fault_cfg = declare_config(self, FaultConfig, 'faults.')

        dt_ctrl = self.sim.control_dt_ns / NS
        self.substeps = max(1, int(round(self.world_cfg.physics_hz * dt_ctrl)))
        if abs(self.substeps / self.world_cfg.physics_hz - dt_ctrl) > 1e-9:
            msg = (
                f'world.physics_hz ({self.world_cfg.physics_hz}) must be an integer multiple of '
                f'sim.control_rate_hz ({self.sim.control_rate_hz})'
            )
            raise SimError(msg)
        self.physics_dt = 1.0 / self.world_cfg.physics_hz

        self.model = DeckMotionModel(self.sea, self.ship, self.sim.seed)
        span = self.model.duration_s
        if span is not None and (self.sim.duration_s == 0.0 or self.sim.duration_s > span):
            what = (
                '0 (until stopped) would run'
                if self.sim.duration_s == 0.0
                else f'{self.sim.duration_s:g} s runs'
            )
            msg = (
                f'sim.duration_s: {what} past the end of sea.record_csv ({span:.1f} s of sim time '
                f'from sea.record_start_s); allowed (0, {span:.1f}] s with a record'
            )
            raise SimError(msg)
        self.step_target = HeaveStep(self.sim.step_height_m, self.sim.step_time_s)
        self.sensor = MotionSensor(
            self.sensor_cfg, dt_ctrl, self.sim.seed + 1, truth_dt_s=self.physics_dt
        )
        deg = np.radians(1.0)
        sigma = np.array(
            [
                self.sensor_cfg.noise_heave_m,
                self.sensor_cfg.noise_angle_deg * deg,
                self.sensor_cfg.noise_angle_deg * deg,
            ]
        )
        self._frozen_xy_yaw: tuple[np.ndarray, float] | None = None
        self.faults = (
            SensorFaults(self.fault_cfg, dt_ctrl, sigma, self.sim.seed)
            if self.fault_cfg.sensor_active
            else None
        )
        self.dropout_pending = False  # lockstep: this tick published no measurement
        self.dropout_ticks = 0
        self.dropout_commands = 0  # commands taken while the measurement was missing
        # stamp of the last accepted command (None: none yet; the legs rest at neutral)
        self.last_cmd_ns: int | None = None
        self.platform_ref = WavePlatformReference(self.limits, self.physics_dt)
        self.neutral_lengths = inverse_kinematics(self.geometry, self.geometry.neutral_pose)
        self.world = SimWorld(self.world_cfg, self.geometry)
        deck0 = self._deck_target(0.0)
        self.platform_ref.reset(deck0)
        self.world.reset(deck0, self.geometry.neutral_pose)
        self.actuators = LegActuators(
            self.actuator_cfg, self.geometry, self.physics_dt, self.neutral_lengths
        )
        self.last_cmd = (self.neutral_lengths.copy(), np.zeros(6))

        self.pub_clock = self.create_publisher(Clock, c.CLOCK, c.CLOCK_QOS)
        self.qos_watch = qw = QosWatch(self)
        self.pub_elev = qw.publisher(PointStamped, c.WAVE_ELEVATION)
        self.pub_true = qw.publisher(PoseStamped, c.DECK_POSE_TRUE)
        self.pub_meas = qw.publisher(PoseStamped, c.DECK_POSE_MEASURED)
        self.pub_joints = qw.publisher(JointState, c.JOINT_STATES)
        self.pub_platform = qw.publisher(PoseStamped, c.PLATFORM_POSE)
        self.diag = DiagnosticsPublisher(self, 'wave_sim')
        self.rejections = Rejections(self)
        self.sub_cmd = qw.subscription(JointTrajectory, c.LEG_COMMAND, self._on_command)
        self.create_service(Trigger, '~/start', self._on_start)

        self.tick = 0
        self.running = False
        self.finished = False
        self.awaiting_ns: int | None = None  # stamp of the tick a command should answer
        self.fresh_command = False  # realtime: the current tick was answered
        self.tick_wall = 0.0  # wall time the current tick was published
        self.misses = 0
        self.latency = LatencyHistogram()  # per-tick sensor -> command latency (bounded memory)
        self.published = {name: 0 for name in ('clock', 'sensors')}
        self.next_diag_ns = 0
        self.wall_start = 0.0
        if self.sim.mode == 'lockstep':
            self._timer = self.create_timer(
                min(0.01, self.sim.deadline_timeout_s / 4), self._check_deadline
            )
        else:
            self._timer = self.create_timer(dt_ctrl, self._realtime_tick)
        self.get_logger().info(
            f'wave_sim ready: {self.sim.mode}, {self.sim.control_rate_hz:g} Hz control, '
            f'{self.world_cfg.physics_hz:g} Hz physics, sea {self.sea.preset}/{self.sea.spectrum}, '
            f'ship {self.ship.mode}, seed {self.sim.seed}, duration {self.sim.duration_s:g} s'
        )
        self.get_logger().info(self.delays_text())
        if self.sim.autostart:
            self.start()

    def delays_text(self) -> str:
        """The delays as applied, against the configured ones (logged once at start)."""
        a_cfg, a = self.actuator_cfg.delay_s, self.actuators.effective_delay_s
        a_text = (
            f'actuator delay {a_cfg:g} s applied as {self.actuators.delay_steps} physics steps of '
            f'{self.physics_dt * 1e3:g} ms = {a:.6g} s'
        )
        if abs(a - a_cfg) > 1e-12:
            a_text += f' (rounded by {(a - a_cfg) * 1e3:+.3g} ms)'
        return (
            f'delays: sensor delay {self.sensor.effective_delay_s:g} s applied exactly (the true deck '
            f'interpolated between {self.world_cfg.physics_hz:g} Hz physics samples); {a_text}'
        )

    # ---- time and run control ------------------------------------------------------------
    @property
    def t_ns(self) -> int:
        return self.tick * self.sim.control_dt_ns

    def start(self) -> bool:
        """Begin ticking (idempotent). Publishes tick 0."""
        if self.running or self.finished:
            return False
        self.running = True
        self.wall_start = time.monotonic()
        self.get_logger().info('simulation started')
        self._publish_tick()
        return True

    def not_ready(self) -> str:
        """Why tick 0 may not go out yet ('' = ready).

        The orchestrator sees the graph from its own DDS participant; this writer may still be
        matching its readers. A tick-0 sample published before the filter's reader has matched is
        lost for good (volatile durability): a deadline miss and a non-reproducible run. So the
        simulator checks its own matches: its measurement writer and its command reader.
        """
        names = self.sim.start_reader_names
        if not names or self.sim.mode != 'lockstep':
            return ''
        topic = self.pub_meas.topic_name
        infos = self.get_subscriptions_info_by_topic(topic)
        missing = sorted(set(names) - {i.node_name for i in infos})
        if missing:
            return f'not ready: {", ".join(missing)} not reading {topic} yet'
        # a reader whose QoS cannot match this writer will never count; every other one must
        # have matched, so an extra reader (a live view, a `topic echo`) never stands in for a
        # named one that is still matching
        offered = self.pub_meas.qos_profile
        need = sum(
            1
            for i in infos
            if qos_check_compatible(offered, i.qos_profile)[0] != QoSCompatibility.ERROR
        )
        have = self.pub_meas.get_subscription_count()
        if have < max(need, len(names)):
            return f'not ready: {topic} has {have} of {max(need, len(names))} matched readers'
        if self.sub_cmd.get_publisher_count() < 1:
            return f'not ready: {c.LEG_COMMAND} has no matched writer'
        return ''

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        why = '' if self.running or self.finished else self.not_ready()
        if why:
            resp.success, resp.message = False, why
            return resp
        resp.success = self.start()
        resp.message = (
            'started' if resp.success else ('finished' if self.finished else 'already running')
        )
        return resp

    def _deck_target(self, t_s: float | np.ndarray) -> np.ndarray:
        """Deck reference [heave, roll, pitch] at t (shape (3,)) or at each t of an array (n, 3)."""
        t = np.asarray(t_s, dtype=float)
        if self.sim.scenario == 'step':
            return self.step_target.motion(t)
        return np.asarray(self.model.motion(t), dtype=float)

    def _true_deck(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The PyBullet deck now: position (3,), quaternion (4,), rpy (3,) and [heave, roll, pitch] (3,)."""
        deck_pos, deck_quat = self.world.deck_pose()
        rpy = rpy_from_quat(*deck_quat)
        return deck_pos, deck_quat, rpy, np.array([deck_pos[2], rpy[0], rpy[1]])

    # ---- tick: publish sensors ------------------------------------------------------------
    def _publish_tick(self) -> None:
        t_ns = self.t_ns
        t_s = t_ns / NS
        if self.sim.duration_s > 0 and t_ns > int(round(self.sim.duration_s * NS)):
            self._finish()
            return
        stamp = ns_to_stamp(t_ns)
        self.pub_clock.publish(Clock(clock=stamp))
        self.published['clock'] += 1

        deck_pos, deck_quat, rpy, true_hrp = self._true_deck()
        meas = self.sensor.measure(t_s, true_hrp)

        elev = PointStamped()
        elev.header.stamp, elev.header.frame_id = stamp, c.FRAME_WORLD
        elev.point.z = float(self.model.elevation(t_s)) if self.sim.scenario == 'sea' else 0.0
        self.pub_elev.publish(elev)
        self.pub_true.publish(self._pose(stamp, deck_pos, deck_quat))
        if self.faults is None:
            mq = quat_from_rpy(meas[1], meas[2], rpy[2])
            self.pub_meas.publish(
                self._pose(stamp, np.array([deck_pos[0], deck_pos[1], meas[0]]), mq)
            )
        else:
            self._publish_faulty(meas, deck_pos, rpy[2])
        lengths, vels, forces = self.world.leg_states()
        js = JointState()
        js.header.stamp, js.header.frame_id = stamp, c.FRAME_DECK
        js.name = list(c.LEG_NAMES)
        js.position, js.velocity, js.effort = lengths.tolist(), vels.tolist(), forces.tolist()
        self.pub_joints.publish(js)
        ppos, pquat = self.world.platform_pose()
        self.pub_platform.publish(self._pose(stamp, ppos, pquat))
        self.published['sensors'] += 1
        if t_ns >= self.next_diag_ns:
            self._publish_diagnostics()
            self.next_diag_ns = t_ns + int(round(self.sim.diagnostics_period_s * NS))
        self.tick_wall = time.monotonic()
        if (
            self.faults is not None
            and self.faults.is_dropout(self.tick)
            and self.sim.mode == 'lockstep'
        ):
            self.dropout_pending = True  # no command can answer this tick: step on (see faults.py)
            return
        self.awaiting_ns = t_ns

    def _publish_faulty(self, meas: np.ndarray, deck_pos: np.ndarray, yaw: float) -> None:
        """Publish /deck/pose_measured through the sensor faults (none, one or two messages)."""
        assert self.faults is not None
        if self.faults.is_frozen(self.tick):  # a stuck sensor repeats its whole reading
            if self._frozen_xy_yaw is None:
                self._frozen_xy_yaw = (deck_pos.copy(), yaw)
            deck_pos, yaw = self._frozen_xy_yaw
        for k, y in self.faults.apply(self.tick, meas):
            # a non-finite reading has a non-finite orientation too (math.cos(inf) would raise)
            mq = quat_from_rpy(y[1], y[2], yaw) if np.all(np.isfinite(y)) else np.full(4, y[1])
            self.pub_meas.publish(
                self._pose(
                    ns_to_stamp(k * self.sim.control_dt_ns),
                    np.array([deck_pos[0], deck_pos[1], y[0]]),
                    mq,
                )
            )

    @staticmethod
    def _pose(stamp: object, pos: np.ndarray, quat: np.ndarray) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = stamp, c.FRAME_WORLD
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = float(pos[0]), float(pos[1]), float(pos[2])
        o.x, o.y, o.z, o.w = (float(v) for v in quat)
        return msg

    # ---- commands and stepping ------------------------------------------------------------
    def _valid_command(self, msg: JointTrajectory) -> tuple[np.ndarray, np.ndarray] | None:
        """(lengths (6,), velocities (6,)) of a well-formed finite command; None (counted) if not."""
        if list(msg.joint_names) != list(c.LEG_NAMES) or len(msg.points) != 1:
            self.rejections.reject(
                'malformed', f'joint_names={list(msg.joint_names)}, points={len(msg.points)}'
            )
            return None
        pt = msg.points[0]
        pos = np.asarray(pt.positions, dtype=float)
        vel = np.asarray(pt.velocities, dtype=float) if len(pt.velocities) else np.zeros(6)
        if (
            pos.shape != (6,)
            or vel.shape != (6,)
            or not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)))
        ):
            self.rejections.reject('invalid_values', f'positions={pos.tolist()}')
            return None
        return pos, vel

    def _within_limits(self, cmd: tuple[np.ndarray, np.ndarray], stamp_ns: int) -> bool:
        """True if ``cmd`` stamped ``stamp_ns`` keeps the leg limits; else counted 'out_of_limits'.

        The reference is the last accepted command; before the first one it is the neutral
        lengths one tick before tick 0 (the controller starts at rest there, and its first step,
        answering tick 0 or later, is one limited step from them).
        """
        ref_ns = self.last_cmd_ns if self.last_cmd_ns is not None else -self.sim.control_dt_ns
        why = command_violation(self.geometry, *cmd, self.last_cmd[0], (stamp_ns - ref_ns) / NS)
        if why:
            self.rejections.reject(c.REJECT_OUT_OF_LIMITS, f'command for {stamp_ns} ns: {why}')
            return False
        return True

    def _on_command(self, msg: JointTrajectory) -> None:
        if not self.running:
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        cmd = self._valid_command(msg)
        if cmd is None:
            return  # refused for its content (counted): never applied, answers no tick
        if self.sim.mode == 'realtime':
            if self.last_cmd_ns is not None and stamp_ns <= self.last_cmd_ns:
                self.rejections.reject(
                    'stale_stamp', f'command for {stamp_ns} ns after one for {self.last_cmd_ns} ns'
                )
                return
            if not self._within_limits(cmd, stamp_ns):
                return
            # the answer to this tick, or a late answer to an older one: the newest command
            self.last_cmd, self.last_cmd_ns = cmd, stamp_ns
            if stamp_ns == self.awaiting_ns:
                self.fresh_command = True
                self.latency.add(time.monotonic() - self.tick_wall)
            return
        if (
            self.dropout_pending
            and stamp_ns <= self.t_ns
            and (self.last_cmd_ns is None or stamp_ns > self.last_cmd_ns)
        ):
            if self._within_limits(cmd, stamp_ns):  # newest command: applied at the next step
                self.last_cmd, self.last_cmd_ns = cmd, stamp_ns
                self.dropout_commands += 1
            return
        if stamp_ns != self.awaiting_ns:
            self.rejections.reject(
                'stale_stamp', f'command for {stamp_ns} ns while at {self.awaiting_ns} ns'
            )
            return
        if not self._within_limits(cmd, stamp_ns):
            return  # the tick waits on for a command within the limits (or its deadline)
        self.last_cmd, self.last_cmd_ns = cmd, stamp_ns
        self.latency.add(time.monotonic() - self.tick_wall)
        self._advance()

    def _check_deadline(self) -> None:
        if self.running and self.dropout_pending:
            self.dropout_pending = False
            self.dropout_ticks += 1
            self._advance()
            return
        # tick 0 gets a longer wait: the first callback of every node pays lazy imports and first
        # solves (seen > 2 s on a loaded machine), which says nothing about the steady state
        timeout = (
            self.sim.deadline_timeout_s
            if self.tick > 0
            else max(self.sim.deadline_timeout_s, self.sim.first_tick_timeout_s)
        )
        if (
            self.running
            and self.awaiting_ns is not None
            and time.monotonic() - self.tick_wall > timeout
        ):
            self.misses += 1
            self.get_logger().warning(
                f'deadline miss #{self.misses} at t={self.awaiting_ns / NS:.3f} s: no leg command within '
                f'{timeout} s; holding the last command'
            )
            self._advance()

    def _realtime_tick(self) -> None:
        if not self.running:
            return
        if self.tick > 0 and not self.fresh_command:
            self.misses += 1  # no command answered the previous tick in time: the last one is held
        self.fresh_command = False
        self._advance()

    def _advance(self) -> None:
        """Apply the held command and step physics from t_k to t_{k+1}; publish tick k+1."""
        if self.sim.mode == 'lockstep':
            self.awaiting_ns = None
        self.actuators.command(*self.last_cmd)
        t0 = self.t_ns / NS
        targets = self._deck_target(t0 + self.physics_dt * np.arange(1, self.substeps + 1))
        hrp, hrp_vel = self.platform_ref.run(targets)  # = one step() per substep, bit for bit
        n0 = self.tick * self.substeps
        for i in range(self.substeps):
            self.world.set_deck_target(hrp[i], hrp_vel[i])
            self.world.set_leg_targets(*self.actuators.step())
            self.world.step(1)
            t_i = (n0 + i + 1) * self.physics_dt  # the last substep is the next tick: read there
            if i + 1 < self.substeps and self.sensor.wants(t_i):
                self.sensor.record(t_i, self._true_deck()[3])
        self.tick += 1
        self._publish_tick()

    def _finish(self) -> None:
        self.running = False
        self.finished = True
        self.awaiting_ns = None
        wall = time.monotonic() - self.wall_start
        self._publish_diagnostics(message='finished')
        self.get_logger().info(
            f'finished: {self.tick} ticks ({self.tick * self.sim.control_dt_ns / NS:.2f} s sim) in {wall:.2f} s wall, '
            f'real-time factor {self.tick * self.sim.control_dt_ns / NS / max(wall, 1e-9):.1f}, '
            f'{self.misses} deadline misses'
        )

    # ---- diagnostics ----------------------------------------------------------------------
    def stats(self) -> dict[str, object]:
        """Counters of the run so far (also on /diagnostics).

        ``commands_out_of_limits``: commands refused for their values since the start
        (``rejected_invalid_values`` + ``rejected_out_of_limits``: non-finite, outside the stroke
        or too fast); none of them reached the actuator model.
        """
        lat = self.latency
        out: dict[str, object] = {
            'sim_time_s': self.t_ns / NS,
            'ticks': self.tick,
            'deadline_misses': self.misses,
            'commands_rejected': self.rejections.total,
            c.COMMANDS_OUT_OF_LIMITS: self.rejections.counts['invalid_values']
            + self.rejections.counts[c.REJECT_OUT_OF_LIMITS],
            'incompatible_qos': self.qos_watch.incompatible_total,
            'latency_p50_ms': 1e3 * lat.percentile(50),
            'latency_p99_ms': 1e3 * lat.percentile(99),
            'latency_max_ms': 1e3 * lat.max_s,
            'published_clock': self.published['clock'],
            'published_sensor_ticks': self.published['sensors'],
        }
        out.update({f'leg_saturation_{k}': v for k, v in self.actuators.counts.items()})
        out.update({f'wave_platform_clip_{k}': v for k, v in self.platform_ref.counts.items()})
        out.update(self.rejections.diagnostic_values())
        if self.faults is not None:
            out['sensor_dropout_ticks'] = self.dropout_ticks
            out['dropout_commands_applied'] = self.dropout_commands
            out.update({f'fault_{k}': v for k, v in self.faults.counts.items()})
        return out

    def _publish_diagnostics(self, message: str = 'running') -> None:
        st = self.stats()
        level = 1 if st['deadline_misses'] or st['commands_rejected'] else 0
        self.diag.publish(st, level=level, message=message, stamp=ns_to_stamp(self.t_ns))

    def close(self) -> None:
        """Release the PyBullet world."""
        self.world.close()


def main(args: list[str] | None = None) -> int:
    return run_node(WaveSimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
