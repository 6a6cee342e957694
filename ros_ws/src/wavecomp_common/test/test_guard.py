"""The lifeline guard of an external node (wavecomp_common.guard), on plain processes: it stops
the node's process group when the lifeline closes (SIGINT, then SIGTERM, then SIGKILL for one
that ignores both), and exits by itself once the node has exited."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from wavecomp_common.guard import STOP_WAIT_S, start_guard

IGNORES_STOPS = (
    'import signal, time\n'
    'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
    'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
    'print("ready", flush=True)\n'
    'time.sleep(120)\n'
)


def _gone(proc: subprocess.Popen[bytes], within_s: float) -> bool:
    try:
        proc.wait(timeout=within_s)
    except subprocess.TimeoutExpired:
        return False
    return True


@pytest.fixture
def lifeline() -> Iterator[tuple[int, int]]:
    r, w = os.pipe()
    yield r, w
    for fd in (r, w):
        try:
            os.close(fd)
        except OSError:
            pass


def _node(*argv: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        list(argv), start_new_session=True, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL
    )


def test_a_closed_lifeline_stops_the_node_s_group_with_sigint(lifeline: tuple[int, int]) -> None:
    r, w = lifeline
    # a shell whose child sleeps: the group, not only the leader, must go
    node = _node('sh', '-c', 'sleep 120 & echo ready; wait')
    assert node.stdout is not None and node.stdout.readline() == b'ready\n'
    guard = start_guard(node.pid, r, 'test-node', dict(os.environ))
    time.sleep(0.5)
    assert guard.poll() is None and node.poll() is None  # the lifeline is open: nothing happens
    os.close(w)  # the orchestrator is gone
    assert _gone(node, STOP_WAIT_S[0] + 1.0)
    assert _gone(guard, 5.0) and guard.returncode == 0
    children = subprocess.run(['pgrep', '-g', str(node.pid)], capture_output=True, text=True)
    assert children.stdout.strip() == ''  # the background sleep went with its group


def test_a_node_that_ignores_sigint_and_sigterm_is_killed(lifeline: tuple[int, int]) -> None:
    r, w = lifeline
    node = _node(sys.executable, '-c', IGNORES_STOPS)
    assert node.stdout is not None and node.stdout.readline() == b'ready\n'
    guard = start_guard(node.pid, r, 'stubborn', dict(os.environ))
    time.sleep(0.3)
    t0 = time.monotonic()
    os.close(w)
    assert _gone(node, sum(STOP_WAIT_S) + 3.0)
    assert node.returncode == -9  # SIGKILL, after both waits
    assert time.monotonic() - t0 >= sum(STOP_WAIT_S) - 0.5
    assert _gone(guard, 5.0)


def test_the_guard_exits_when_its_node_does(lifeline: tuple[int, int]) -> None:
    r, _w = lifeline  # the lifeline stays open: the run goes on
    node = _node('sleep', '1')
    guard = start_guard(node.pid, r, 'short', dict(os.environ))
    assert _gone(node, 5.0)
    assert _gone(guard, 5.0) and guard.returncode == 0
