"""How the orchestrator tells the run's own publishers from strangers when discovery has not (or no
longer) named them (the kill-9 restart flake: a killed predictor's endpoints outlived the 2 s
grace unnamed at its DDS lease expiry, and the run was failed for a "rogue" of its own).

An endpoint is judged by its DDS participant: one seen before under a node name is that node's,
one whose Fast DDS GUID carries the pid of a process the run started is the run's. The GUID layout
is Fast DDS's, so it is checked here against live processes, not assumed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Any

import pytest

from wave_bringup.graph import UNKNOWN_NODE, fastdds_pid16, participant_prefix
from wave_bringup.monitor import GraphMonitor
from wave_bringup.orchestrator import ros_env

CHILD = """
import time, rclpy
from diagnostic_msgs.msg import DiagnosticArray
rclpy.init()
node = rclpy.create_node('stranger_kid')
pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
time.sleep(60)
"""


def test_a_fastdds_guid_carries_the_pid_of_its_process(ros_domain_id: int) -> None:
    """The layout fastdds_pid16 reads (vendor 01 0f, host 2 bytes, pid's low 16 bits little-endian)
    holds for this process's participant and for a child process's."""
    env = ros_env(ros_domain_id, 'LOCALHOST')
    child = subprocess.Popen([sys.executable, '-c', CHILD], env=env)
    mon = GraphMonitor(ros_domain_id)
    try:
        infos: list[Any] = []
        end = time.monotonic() + 20.0
        while time.monotonic() < end:
            mon.spin(0.1)
            infos = mon.node.get_publishers_info_by_topic('/diagnostics')
            if any(i.node_name == 'stranger_kid' for i in infos):
                break
        by_name = {i.node_name: participant_prefix(i.endpoint_gid) for i in infos}
        assert 'stranger_kid' in by_name, f'the child never showed up: {infos}'
        assert fastdds_pid16(by_name['stranger_kid']) == child.pid & 0xFFFF
        rosout = mon.node.get_publishers_info_by_topic('/rosout')
        mine = [
            participant_prefix(i.endpoint_gid) for i in rosout if i.node_name == mon.node.get_name()
        ]
        assert mine and fastdds_pid16(mine[0]) == os.getpid() & 0xFFFF
    finally:
        child.kill()
        child.wait()
        mon.close()


def test_another_vendors_prefix_is_not_read() -> None:
    assert fastdds_pid16(bytes.fromhex('0110aabbccdd000000000000')) is None  # Cyclone's vendor id
    assert fastdds_pid16(bytes.fromhex('010f78fdcf2c21a800000000')) == 0x2CCF


@dataclass
class Info:
    node_name: str
    endpoint_gid: bytes


def _gid(pid: int, salt: int) -> bytes:
    """A Fast DDS endpoint GID of process ``pid`` (salt: the random bytes), entity id 0x1303."""
    pid16 = (pid & 0xFFFF).to_bytes(2, 'little')
    return b'\x01\x0f\x78\xfd' + pid16 + bytes([salt, 7]) + bytes(4) + b'\x00\x00\x13\x03'


class FakeNode:
    def __init__(self) -> None:
        self.infos: list[Info] = []

    def get_publishers_info_by_topic(self, topic: str) -> list[Info]:
        return list(self.infos) if topic == '/diagnostics' else []


def _monitor() -> tuple[GraphMonitor, FakeNode]:
    mon = object.__new__(GraphMonitor)  # only what rogue_publishers reads: no DDS participant
    node = FakeNode()
    mon.node = node  # type: ignore[assignment]
    mon.participant_names = {}
    return mon, node


EXPECTED = {'/diagnostics': {'predictor'}}


def test_a_named_participant_that_loses_its_name_stays_its_nodes() -> None:
    """A killed node's endpoints, named until its lease expires, unnamed for a moment after."""
    mon, node = _monitor()
    node.infos = [Info('predictor', _gid(4242, 1))]
    assert mon.rogue_publishers(EXPECTED) == []
    node.infos = [Info(UNKNOWN_NODE, _gid(4242, 1))]
    assert mon.rogue_publishers(EXPECTED) == []


def test_an_unnamed_endpoint_of_a_process_the_run_started_is_not_a_stranger() -> None:
    """A restarted node's writers, seen before its node names arrive."""
    mon, node = _monitor()
    node.infos = [Info(UNKNOWN_NODE, _gid(70000 + 4243, 2))]
    assert mon.rogue_publishers(EXPECTED, own_pids={70000 + 4243}) == []


def test_unnamed_or_named_strangers_are_reported() -> None:
    mon, node = _monitor()
    node.infos = [Info('predictor', _gid(4242, 1)), Info(UNKNOWN_NODE, _gid(5000, 3))]
    (line,) = mon.rogue_publishers(EXPECTED, own_pids={4242})
    assert UNKNOWN_NODE in line  # the caller's grace decides (test_orchestrator_checks)
    node.infos.append(Info('x', _gid(4242, 1)))  # a stranger node inside a known participant
    lines = mon.rogue_publishers(EXPECTED, own_pids={4242})
    assert any("'x'" in line for line in lines), lines
    node.infos = [Info('predictor', _gid(4242, 1)), Info('predictor', _gid(6000, 4))]
    assert mon.rogue_publishers(EXPECTED) == [
        "/diagnostics has 2 publishers named 'predictor' (one expected)"
    ]
    assert mon.rogue_publishers(EXPECTED, {'predictor'}) == []  # restarted: duplicates allowed


@pytest.mark.parametrize('same_participant_named_later', [False, True])
def test_a_prefix_of_another_vendor_gets_the_grace(same_participant_named_later: bool) -> None:
    mon, node = _monitor()
    gid = b'\x01\x10' + _gid(4242, 1)[2:]
    node.infos = [Info(UNKNOWN_NODE, gid)]
    assert len(mon.rogue_publishers(EXPECTED, own_pids={4242})) == 1
    if same_participant_named_later:
        node.infos = [Info('predictor', gid)]
        assert mon.rogue_publishers(EXPECTED) == []
        node.infos = [Info(UNKNOWN_NODE, gid)]
        assert mon.rogue_publishers(EXPECTED) == []  # now a known participant
