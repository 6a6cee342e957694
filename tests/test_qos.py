"""Transport QoS (issue 9): best-effort vs reliable data topics, and a mismatch made visible.

* The whole multi-process graph on best-effort data topics (``run.qos_reliability``) against the
  same seed on reliable ones: lockstep keeps one message per topic in flight, so on one host a
  best-effort run loses nothing and gives the reliable run's numbers exactly (asserted; across a
  lossy network a lost message would be a counted deadline miss with the command held).
* A reliable subscription never matches a best-effort publisher: the node logs an error naming
  the topic and counts ``incompatible_qos`` on /diagnostics instead of silently starving.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

from wave_bringup.bag.diff import DATA_PREFIXES
from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import DECK_POSE_MEASURED
from wavecomp_common.transport import data_qos

LOG_TOPICS = {'/rosout', '/parameter_events'}
DURATION_S = 10.0


def _bag(run_dir: Path) -> tuple[dict[str, int], dict[str, str]]:
    """(message count, offered reliability of the first publisher) per data topic (wavecomp bag
    diff's: /diagnostics also carries the wall-clock reports of the writers before tick 0)."""
    counts, rel = {}, {}
    with AnyReader([run_dir]) as r:
        for c in r.connections:
            if c.topic in LOG_TOPICS or not c.topic.startswith(DATA_PREFIXES):
                continue
            counts[c.topic] = c.msgcount
            qos = c.ext.offered_qos_profiles
            rel[c.topic] = str(qos[0].reliability) if isinstance(qos, list) and qos else str(qos)
    return counts, rel


@pytest.mark.multiprocess
def test_best_effort_graph_gives_the_reliable_numbers(tmp_path: Path) -> None:
    runs = {}
    for rel in ('reliable', 'best_effort'):
        cfg = load_config(
            overrides={
                'run': {
                    'duration_s': DURATION_S,
                    'warmup_s': 2.0,
                    'seed': 5,
                    'report': False,
                    'qos_reliability': rel,
                }
            }
        )
        m = run_experiment(cfg, tmp_path, run_id=rel, progress=False, quiet=True)
        assert m['exit_code'] == 0, m.get('error')
        assert m['legs']['commands_out_of_limits'] == 0
        assert m['sim_stats']['incompatible_qos'] == 0
        runs[rel] = (m, *_bag(tmp_path / rel))
    ticks = int(round(DURATION_S * 50.0)) + 1
    (m_r, c_r, q_r), (m_b, c_b, q_b) = runs['reliable'], runs['best_effort']
    # the recorder subscribed with what was offered (as rosbag2 does)
    for topic in (
        '/deck/pose_measured',
        '/deck/pose_filtered',
        '/deck/pose_predicted',
        '/stewart/leg_command',
    ):
        assert 'RELIABLE' in q_r[topic].upper() and 'BEST_EFFORT' in q_b[topic].upper(), (
            q_r[topic],
            q_b[topic],
        )
    assert m_r['deadline_misses'] == 0 and c_r['/stewart/leg_command'] == ticks
    # best effort on one host: nothing lost (one message per topic in flight, depth 100), so the
    # same numbers and the same bag counts as the reliable run
    assert m_b['deadline_misses'] == 0 and c_b['/stewart/leg_command'] == ticks
    for key in ('deck_rms', 'platform_rms', 'reduction_pct', 'prediction', 'legs'):
        assert m_b[key] == m_r[key], key
    assert c_b == c_r


def test_best_effort_config_is_checked() -> None:
    with pytest.raises(ConfigError, match='qos_reliability'):
        load_config(overrides={'run': {'qos_reliability': 'best-effort'}})


def test_incompatible_qos_is_logged_and_counted(ros_context: object) -> None:
    """A best-effort publisher feeding the (reliable) filter: no match, an error and a count."""
    from hinf_filter.hinf_filter_node import HinfFilterNode

    ex = SingleThreadedExecutor(context=ros_context)
    filt = HinfFilterNode(
        context=ros_context, parameter_overrides=[Parameter('qos_reliability', value='reliable')]
    )
    peer = Node('qos_peer', context=ros_context)
    pub = peer.create_publisher(PoseStamped, DECK_POSE_MEASURED, data_qos('best_effort'))
    ex.add_node(filt)
    ex.add_node(peer)
    try:
        deadline = time.monotonic() + 10.0
        while filt.qos_watch.incompatible_total == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert filt.qos_watch.counts[DECK_POSE_MEASURED] >= 1
        assert filt.diagnostics_values()['incompatible_qos'] >= 1
        assert pub.get_subscription_count() == 0  # DDS did not match them
        # the same publisher matches a best-effort filter
        be = HinfFilterNode(
            context=ros_context,
            parameter_overrides=[Parameter('qos_reliability', value='best_effort')],
        )
        ex.add_node(be)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 1 and be.qos_watch.incompatible_total == 0
        ex.remove_node(be)
        be.destroy_node()
    finally:
        ex.remove_node(filt)
        ex.remove_node(peer)
        filt.destroy_node()
        peer.destroy_node()
        ex.shutdown()
    assert rclpy.ok(context=ros_context)
