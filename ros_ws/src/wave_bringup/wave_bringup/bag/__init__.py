"""Rosbag2-compatible MCAP bags: write, read, recover, replay (scoring predictors on a replay is
wave_bringup.replay_predict).

Bags are what Jazzy's ``ros2 bag record -s mcap`` writes (DESIGN.md §6); see docs/bags.md.
"""

from __future__ import annotations

from .cli import bag_main
from .errors import BagError
from .msgdefs import message_class, message_definition, type_hash
from .reader import (
    Recovery,
    bag_info,
    format_info,
    needs_recovery,
    read_messages,
    recover,
    recover_bag,
)
from .records import BagInfo, BagMessage, FileInfo, TopicInfo
from .replay import ReplayStats, replay_bag, replay_main
from .writer import BagWriter

__all__ = [
    'BagError',
    'BagInfo',
    'BagMessage',
    'BagWriter',
    'FileInfo',
    'Recovery',
    'ReplayStats',
    'TopicInfo',
    'bag_info',
    'bag_main',
    'format_info',
    'message_class',
    'message_definition',
    'needs_recovery',
    'read_messages',
    'recover',
    'recover_bag',
    'replay_bag',
    'replay_main',
    'type_hash',
]
