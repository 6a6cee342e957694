"""ROS 2 node ``hinf_filter``: /deck/pose_measured -> H-infinity filter -> /deck/pose_filtered.

Per accepted input the node publishes exactly one PoseStamped with the input's header (stamp and
frame_id): heave (position.z), roll and pitch filtered by :class:`~hinf_filter.filter.HinfFilterBank`
(one independent filter each); x, y and yaw are passed through unchanged (the H-infinity design
is for the wave-frequency motions; surge/sway/yaw are not in the paper's model).

Input checks (counted by reason on /diagnostics, logged, state untouched):

* ``out_of_order`` / ``duplicate``: stamp earlier than / equal to the last handled stamp
  (accepted or answered) -> nothing is published;
* ``out_of_range``: a finite pose beyond the physical plausibility bounds ``max_abs_position_m``
  (|x|, |y|, |z|) or ``max_abs_angle_rad`` (|roll|, |pitch|) -> nothing is published and the
  stamp is *not* taken as handled, so the real sensor's sample with the same stamp is still
  filtered (issue 20: any process on the domain can publish on the input topic, and rclpy does
  not say which publisher a sample came from; such a sample must not take the tick);
* ``nan`` / ``inf`` / ``zero_quaternion``: non-finite position or orientation, or a zero
  quaternion;
* ``frozen``: the measurement (all seven pose numbers, bit for bit) has not changed for
  ``frozen_after_s`` of stamps. A live motion sensor never repeats itself exactly (its noise alone
  changes the last bits), so this is a stuck sensor or a stale driver buffer. The first
  ``frozen_after_s`` of a freeze are accepted (the detection latency); the freeze ends with the
  first changed sample, and the filter re-initialises from fresh data if the freeze lasted longer
  than ``gap_reset_s``.

An invalid sample (the last three reasons) is answered, so the lockstep tick still completes, with
an explicit *no valid measurement* sample: the input's stamp and frame, every pose number NaN
(the REP 117 convention for an invalid reading). The predictor then coasts on its model and the
controller holds once the predictor gives up (see wave_predictor.nodes); nobody downstream mistakes
a held value for a measurement. While the sensor is frozen /diagnostics is at ERROR level.

Delay announcements: when the adaptive design re-designs a channel (``design.adaptive_omega0``),
the node publishes the change on ``deck/filter_delay`` (``diagnostic_msgs/DiagnosticArray``,
reliable, transient local; :mod:`wavecomp_common.filter_delay`) ``design.adapt_announce_s`` before
it takes effect, so the controller's lead time follows the filter's delay sample for sample.

Parameters: ``design.*`` (every :class:`~hinf_filter.design.HinfConfig` field, with ranges),
``bypass`` (publish the measurement unfiltered; the filter keeps running so it can be switched
back at runtime) and ``gap_reset_s``. /diagnostics once per second of node (sim) time: counts,
gamma, gamma_min, delay/lag/gain at f0, group delay, the current omega0 per channel.
"""

from __future__ import annotations

import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from hinf_filter.design import HinfConfig, design, filter_delay_s
from hinf_filter.filter import HinfFilterBank
from hinf_filter.node_config import HinfNodeConfig
from wavecomp_common.contract import (
    DECK_POSE_FILTERED,
    DECK_POSE_MEASURED,
    FILTER_DELAY,
    FILTER_DELAY_QOS,
    REJECT_OUT_OF_RANGE,
)
from wavecomp_common.diagnostics import DiagnosticsPublisher, Rejections
from wavecomp_common.filter_delay import fill_status
from wavecomp_common.node_main import run_node
from wavecomp_common.pose import DOF_NAMES, hrp_of, pose_to_vector, vector_to_pose, with_hrp
from wavecomp_common.ros_params import declare_config
from wavecomp_common.time_utils import NS, stamp_to_ns
from wavecomp_common.transport import QosWatch

DESIGN_PREFIX = 'design.'


class HinfFilterNode(Node):
    """Filters deck heave/roll/pitch with the H-infinity filter, one output per accepted input."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('hinf_filter', **kwargs)
        self.node_cfg = declare_config(self, HinfNodeConfig)
        self.cfg = declare_config(self, HinfConfig, DESIGN_PREFIX)
        self.bypass = self.node_cfg.bypass
        self.bank = HinfFilterBank(self.cfg, gap_reset_s=self.node_cfg.gap_reset_s)
        self.design = design(self.cfg)
        self.delay_s = filter_delay_s(
            self.cfg
        )  # the initial design's delay (orchestrator: lead time)
        self.rejections = Rejections(self)
        self.accepted = 0
        self.published = 0
        self.invalid_outputs = 0
        self.frozen_episodes = 0
        self._frozen_ns = round(self.node_cfg.frozen_after_s * NS)
        self._raw_prev: tuple[float, ...] | None = (
            None  # previous measurement, for the freeze check
        )
        self._same_since_ns: int | None = (
            None  # stamp since which it has not changed (set with _raw_prev)
        )
        self._frozen = False
        self._t0_ns: int | None = None
        self._last_ns: int | None = None  # last handled stamp (accepted or answered)
        self._rej_at_last_diag = 0
        self.qos_watch = QosWatch(self)
        self.pub = self.qos_watch.publisher(PoseStamped, DECK_POSE_FILTERED)
        self.sub = self.qos_watch.subscription(PoseStamped, DECK_POSE_MEASURED, self._on_pose)
        self.pub_delay = self.create_publisher(DiagnosticArray, FILTER_DELAY, FILTER_DELAY_QOS)
        self.delay_announced = 0
        self.diag = DiagnosticsPublisher(self, hardware_id='hinf_filter')
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics)
        self.qos_watch.watch_matches(self._publish_diagnostics)  # until the first input
        self.add_on_set_parameters_callback(self._on_set_parameters)
        s = self.design.summary()
        self.get_logger().info(
            f"H-inf filter ({self.cfg.form}, {s['order']} states): f0 {self.cfg.f0_hz:.4f} Hz, "
            f"gamma {s['gamma']:.4g} (min {s['gamma_min']:.4g}), gain {s['gain_f0_db']:+.2f} dB, "
            f"lag {s['phase_lag_deg_f0']:+.2f} deg at f0, delay {self.delay_s:.3f} s, "
            f"bypass={self.bypass}, adaptive_omega0={self.cfg.adaptive_omega0}"
        )

    # ---------------------------------------------------------------- input
    def _on_pose(self, msg: PoseStamped) -> None:
        self.qos_watch.stop_watching_matches()
        t_ns = stamp_to_ns(msg.header.stamp)
        verdict = self.rejections.screen(t_ns, self._last_ns, msg.pose)
        if verdict == 'hold':
            self._answer_invalid(msg, t_ns)
        if verdict:
            return
        v6 = pose_to_vector(msg.pose)
        implausible = self.node_cfg.out_of_range(v6)
        if implausible:  # not answered, stamp not handled: the real sample is still taken
            self.rejections.reject(REJECT_OUT_OF_RANGE, f'stamp {t_ns} ns: {implausible}')
            return
        if self._is_frozen(msg, t_ns):
            self.rejections.reject(
                'frozen', f'measurement unchanged since stamp {self._same_since_ns} ns'
            )
            self._answer_invalid(msg, t_ns)
            return
        if self._t0_ns is None:
            self._t0_ns = t_ns
        hrp = self.bank.update((t_ns - self._t0_ns) / NS, hrp_of(v6))
        if len(self.bank.delay_events) > self.delay_announced:
            self._announce(msg)
        out = PoseStamped()
        out.header = msg.header
        if self.bypass:
            out.pose = msg.pose
        else:
            out.pose = vector_to_pose(with_hrp(v6, hrp))
        self._last_ns = t_ns
        self.accepted += 1
        self._publish(out)

    def _announce(self, msg: PoseStamped) -> None:
        """Publish the bank's new delay changes (stamps made absolute), before this sample's output."""
        assert self._t0_ns is not None
        out = DiagnosticArray()
        out.header.stamp = msg.header.stamp
        t0_s = self._t0_ns / NS
        for ev in self.bank.delay_events[self.delay_announced :]:
            st = DiagnosticStatus()
            fill_status(st, KeyValue, ev._replace(t_start_s=ev.t_start_s + t0_s), 'hinf_filter')
            out.status.append(st)
            self.get_logger().info(f'redesign announced: {st.message}')
        self.delay_announced = len(self.bank.delay_events)
        self.pub_delay.publish(out)

    def _is_frozen(self, msg: PoseStamped, t_ns: int) -> bool:
        """True while the measurement has been bit-identical for ≥ frozen_after_s (logs the edges)."""
        if self._frozen_ns <= 0:
            return False
        p, o = msg.pose.position, msg.pose.orientation
        raw = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
        if raw != self._raw_prev:  # also the first sample (_raw_prev None)
            if self._frozen:
                frozen_s = (t_ns - self._same_since_ns) / NS
                self._frozen = False
                reinit = (
                    '; filter re-initialised from fresh data'
                    if frozen_s > self.node_cfg.gap_reset_s
                    else ''
                )
                self.get_logger().warning(
                    f'sensor live again after {frozen_s:.2f} s frozen{reinit}'
                )
                self._publish_diagnostics()
            self._raw_prev = raw
            self._same_since_ns = t_ns
            return False
        assert self._same_since_ns is not None  # set together with _raw_prev
        if t_ns - self._same_since_ns < self._frozen_ns:
            return False
        if not self._frozen:
            self._frozen = True
            self.frozen_episodes += 1
            self.get_logger().error(
                f'sensor frozen: measurement unchanged for {(t_ns - self._same_since_ns) / NS:.2f} s '
                f'(frozen_after_s {self.node_cfg.frozen_after_s} s); answering with invalid samples'
            )
            self._publish_diagnostics()
        return True

    def _answer_invalid(self, msg: PoseStamped, t_ns: int) -> None:
        """Answer an invalid (newer) sample with an explicit no-measurement sample: all NaN."""
        out = PoseStamped()
        out.header = msg.header
        nan = math.nan
        out.pose.position.x = out.pose.position.y = out.pose.position.z = nan
        out.pose.orientation.x = out.pose.orientation.y = out.pose.orientation.z = (
            out.pose.orientation.w
        ) = nan
        self._last_ns = t_ns
        self.invalid_outputs += 1
        self._publish(out)

    def _publish(self, out: PoseStamped) -> None:
        self.pub.publish(out)
        self.published += 1

    # ---------------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """``bypass`` may change at runtime; design, gap and plausibility parameters need a restart."""
        for p in params:
            if p.name == 'bypass':
                if p.type_ != Parameter.Type.BOOL:
                    return SetParametersResult(successful=False, reason='bypass: expected a bool')
            elif p.name == 'gap_reset_s' or p.name.startswith(DESIGN_PREFIX):
                return SetParametersResult(
                    successful=False,
                    reason=f'{p.name}: restart the node to change the filter design',
                )
            elif p.name in ('max_abs_position_m', 'max_abs_angle_rad'):
                return SetParametersResult(
                    successful=False, reason=f'{p.name}: restart the node to change it'
                )
        for p in params:
            if p.name == 'bypass':
                self.bypass = bool(p.value)
                self.get_logger().info(f'bypass set to {self.bypass}')
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- diagnostics
    def diagnostics_values(self) -> dict[str, object]:
        """The key/values published on /diagnostics."""
        w0 = self.bank.omega0_rad_s
        st = self.bank.stats
        d = self.bank.designs[0]
        vals: dict[str, object] = {
            'accepted': self.accepted,
            'published': self.published,
            'invalid_outputs': self.invalid_outputs,
            'sensor_frozen': self._frozen,
            'frozen_episodes': self.frozen_episodes,
            'rejected_total': self.rejections.total,
            'bypass': self.bypass,
            'form': self.cfg.form,
            'qos_reliability': self.qos_watch.config.qos_reliability,
            'incompatible_qos': self.qos_watch.incompatible_total,
            'gamma': f'{d.gamma:.6g}',
            'gamma_min': f'{d.gamma_min:.6g}',
            'delay_at_f0_s': f'{max(0.0, d.phase_delay_s):.6f}',
            'group_delay_at_f0_s': f'{d.group_delay_s:.4f}',
            'lag_at_f0_deg': f'{d.phase_lag_deg_f0:.4f}',
            'gain_at_f0_db': f'{20.0 * math.log10(d.gain_f0):.4f}',
            'riccati_residual': f'{d.riccati_residual:.3e}',
            'resets': st.resets,
            'gap_resets': st.gap_resets,
            'redesigns': st.redesigns,
            'delay_changes_announced': self.delay_announced,
        }
        vals.update(self.rejections.diagnostic_values())
        vals.update(self.qos_watch.matched_values())
        for name, w, dl in zip(DOF_NAMES, w0, self.bank.delays_s):
            vals[f'omega0_rad_s.{name}'] = f'{w:.6f}'
            vals[f'delay_s.{name}'] = f'{dl:.6f}'
        return vals

    def _publish_diagnostics(self) -> None:
        total = self.rejections.total
        level = 1 if total > self._rej_at_last_diag else 0
        msg = 'rejected inputs in the last period' if level else 'ok'
        if self._frozen:
            level, msg = 2, 'sensor frozen: measurement unchanged, answering with invalid samples'
        self._rej_at_last_diag = total
        self.diag.publish(self.diagnostics_values(), level=level, message=msg)


def main(args: list[str] | None = None) -> int:
    """Console script ``hinf_filter_node``."""
    return run_node(HinfFilterNode, args)


if __name__ == '__main__':
    sys.exit(main())
