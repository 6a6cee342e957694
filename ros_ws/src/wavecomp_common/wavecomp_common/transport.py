"""QoS of the data topics as a node parameter, and incompatible-QoS events made visible.

Every chain node (wave_sim, hinf_filter, the predictor, stewart_controller) declares
``qos_reliability`` (``reliable`` by default, or ``best_effort``) and creates its data-topic
endpoints with :meth:`QosWatch.publisher` / :meth:`QosWatch.subscription`. The orchestrator
sets the same value on every node from
``run.qos_reliability``; the recorder adapts to whatever the publishers offer (as rosbag2 does).

A reliable subscription never matches a best-effort publisher (DDS request/offer rule), so a
mixed graph silently exchanges nothing. :class:`QosWatch` turns that into a logged error naming
the topic and the policy, counted as ``incompatible_qos`` on the node's /diagnostics.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from wavecomp_common.config import param, validate
from wavecomp_common.contract import DATA_QOS
from wavecomp_common.ros_params import declare_config

RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT}


@dataclass(frozen=True)
class TransportConfig:
    """The node parameter that selects the data topics' QoS reliability."""

    qos_reliability: str = param(
        'reliable',
        choices=tuple(RELIABILITY),
        doc='QoS reliability of the data topics (every node of a run must agree)',
    )

    def __post_init__(self) -> None:
        validate(self)


def data_qos(reliability: str = 'reliable') -> QoSProfile:
    """The data-topic profile (contract.DATA_QOS) with the given reliability."""
    return replace_reliability(DATA_QOS, RELIABILITY[reliability])


def replace_reliability(profile: QoSProfile, reliability: ReliabilityPolicy) -> QoSProfile:
    """A copy of ``profile`` with another reliability policy."""
    return QoSProfile(
        history=profile.history,
        depth=profile.depth,
        reliability=reliability,
        durability=profile.durability,
    )


#: wall-clock period of the matched-reader poll before the first input, and of its reports [s]
MATCH_POLL_S = 0.05
MATCH_REPORT_S = 0.5


class QosWatch:
    """Declares ``qos_reliability`` on ``node`` and creates its data-topic endpoints, whose
    incompatible-QoS events are logged once per topic and counted in :attr:`counts`."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.config: TransportConfig = declare_config(node, TransportConfig)
        self.qos = data_qos(self.config.qos_reliability)
        self.counts: Counter[str] = Counter()
        self.publishers: dict[str, Publisher] = {}
        self._match_timer: Timer | None = None
        self._matched_seen: dict[str, int] = {}
        self._match_polls = 0

    def _report(self, side: str, topic: str, info: Any) -> None:
        try:
            policy = QoSPolicyKind(info.last_policy_kind).name.lower()
        except ValueError:
            policy = str(info.last_policy_kind)
        self.counts[topic] += 1
        if self.counts[topic] == 1:
            peer = 'publisher' if side == 'subscription' else 'subscription'
            self._node.get_logger().error(
                f'incompatible QoS on {topic}: this {side} ({self.config.qos_reliability}) cannot match a '
                f'{peer} (policy {policy}); no data flows. Every node of a run needs the same '
                f'qos_reliability (run.qos_reliability)'
            )

    def publisher(self, msg_type: Any, topic: str) -> Publisher:
        """``node.create_publisher`` on a data topic: the data QoS, incompatible-QoS events watched."""
        events = PublisherEventCallbacks(
            incompatible_qos=lambda info: self._report('publisher', topic, info)
        )
        pub = self._node.create_publisher(msg_type, topic, self.qos, event_callbacks=events)
        self.publishers[topic] = pub
        return pub

    def matched_values(self) -> dict[str, int]:
        """``{'matched.<topic>': readers matched}`` for every data publisher made here (what the
        orchestrator waits for before tick 0: the writer's side of DDS matching)."""
        return {f'matched.{t}': p.get_subscription_count() for t, p in self.publishers.items()}

    def watch_matches(self, report: Callable[[], None]) -> None:
        """Until :meth:`stop_watching_matches` (call it on the first input): ``report()`` (publish
        /diagnostics with :meth:`matched_values`) at once whenever a data publisher's matched-reader
        count changes, and every :data:`MATCH_REPORT_S` anyway (a status sent before the
        orchestrator's reader matched is lost). On the wall clock: sim time stands still until
        tick 0, which is what this is waiting for.

        A lockstep tick published before every reader of the topic has matched is lost for good
        (volatile): a deadline miss at t = 0 and a run that differs from its seed's other runs.
        """
        steady = Clock(clock_type=ClockType.STEADY_TIME)

        def poll() -> None:
            now = {t: p.get_subscription_count() for t, p in self.publishers.items()}
            self._match_polls += 1
            every = max(1, round(MATCH_REPORT_S / MATCH_POLL_S))
            if now != self._matched_seen or self._match_polls % every == 0:
                self._matched_seen = now
                report()

        self._match_timer = self._node.create_timer(MATCH_POLL_S, poll, clock=steady)

    def stop_watching_matches(self) -> None:
        if self._match_timer is not None:
            self._node.destroy_timer(self._match_timer)
            self._match_timer = None

    def subscription(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None]
    ) -> Subscription:
        """``node.create_subscription`` on a data topic: the data QoS, incompatible-QoS events watched."""
        events = SubscriptionEventCallbacks(
            incompatible_qos=lambda info: self._report('subscription', topic, info)
        )
        return self._node.create_subscription(
            msg_type, topic, callback, self.qos, event_callbacks=events
        )

    @property
    def incompatible_total(self) -> int:
        return sum(self.counts.values())


__all__ = ['RELIABILITY', 'QosWatch', 'TransportConfig', 'data_qos', 'replace_reliability']
