"""Topic names, frames and QoS of the graph (DESIGN.md §4). Names are relative (remappable)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CLOCK = '/clock'
WAVE_ELEVATION = 'wave/elevation'
DECK_POSE_TRUE = 'deck/pose_true'
DECK_POSE_MEASURED = 'deck/pose_measured'
DECK_POSE_FILTERED = 'deck/pose_filtered'
DECK_POSE_PREDICTED = 'deck/pose_predicted'
LEG_COMMAND = 'stewart/leg_command'
JOINT_STATES = 'stewart/joint_states'
PLATFORM_POSE = 'platform/pose'
DIAGNOSTICS = '/diagnostics'
#: hinf_filter -> stewart_controller: announced filter-delay changes (wavecomp_common.filter_delay)
FILTER_DELAY = 'deck/filter_delay'

FRAME_WORLD = 'world'
FRAME_DECK = 'deck'
FRAME_PLATFORM = 'platform'

LEG_NAMES = tuple(f'leg_{i}' for i in range(1, 7))

#: Rejection reasons of the range checks (issue 20), counted by ``Rejections.reject`` and shown on
#: /diagnostics as ``rejected_<reason>`` like every other reason (Rejections.diagnostic_values).
#: wave_sim: a leg command outside the stroke, or faster than the leg speed limit.
REJECT_OUT_OF_LIMITS = 'out_of_limits'
#: the chain's nodes: a deck pose beyond the physical plausibility bounds of the node's config.
REJECT_OUT_OF_RANGE = 'out_of_range'
#: wave_sim /diagnostics key: cumulative count of leg commands refused for their values
#: (non-finite, outside the stroke or too fast); the orchestrator fails a run on any.
COMMANDS_OUT_OF_LIMITS = 'commands_out_of_limits'

#: Data topics: reliable, deep enough that lockstep never drops (one message in flight per tick).
DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: /clock as published by wave_sim (reliable; rclpy's time source subscribes best-effort, depth 1).
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
FILTER_DELAY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
DIAG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
