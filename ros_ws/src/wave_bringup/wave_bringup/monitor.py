"""The orchestrator's own ROS node: sees the graph, starts the simulator, follows the run."""

from __future__ import annotations

import time
from collections.abc import Collection
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from wave_bringup.graph import (
    UNKNOWN_NODE,
    fastdds_pid16,
    missing_links,
    participant_prefix,
    writer_matches,
)
from wavecomp_common.contract import DIAG_QOS
from wavecomp_common.spin import make_executor, spin_for
from wavecomp_common.time_utils import NS, stamp_to_ns

#: sim seconds per wall second no simulator of this project reaches (physics alone runs at
#: 39-48x, the graph at 2-3x): a larger /clock step since the last message taken is a clock jump
MAX_SIM_RATE = 100.0


def _parse(value: str) -> Any:
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


class GraphMonitor:
    """A node in the run's domain (own Context) that checks and follows the graph."""

    def __init__(self, domain_id: int, executor: str = 'single') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f'wavecomp_orchestrator_{domain_id}', context=self.context)
        self.executor = make_executor(executor, self.context)  # the run's (run.executor)
        self.executor.add_node(self.node)
        self.sim_time_s = 0.0
        self.clock_time_s = 0.0
        self.finished = False
        self.sim_stats: dict[str, Any] = {}
        self.node_status: dict[str, dict[str, Any]] = {}
        self.recorder_matched: set[str] = set()
        #: node name → (wall monotonic, sim time) of its last /diagnostics status (heartbeat)
        self.status_seen: dict[str, tuple[float, float]] = {}
        #: first /clock jump seen (a step back, or forward by more than clock_jump_s), one line
        self.clock_fault: str | None = None
        self.clock_jump_s = 1.0
        self._last_clock_s: float | None = None
        self._last_clock_wall: float | None = None  # monotonic time of the last /clock taken
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, DIAG_QOS)
        self._start = self.node.create_client(Trigger, '/wave_sim/start')
        #: DDS participants (GUID prefixes) seen publishing under a node name: the names they had
        self.participant_names: dict[bytes, set[str]] = {}

    def _on_clock(self, msg: Clock) -> None:
        t = stamp_to_ns(msg.clock) / NS
        now = time.monotonic()
        last = self._last_clock_s
        # /clock is taken best-effort, keep-last 5: a monitor starved of CPU for a while misses
        # ticks, so a forward step is a jump only if no simulator could have made it in the wall
        # time since the last message (MAX_SIM_RATE); a step back always is
        wall = 0.0 if self._last_clock_wall is None else now - self._last_clock_wall
        if (
            last is not None
            and self.clock_fault is None
            and (t < last or t - last > self.clock_jump_s + MAX_SIM_RATE * wall)
        ):
            self.clock_fault = (
                f'/clock jumped from {last:.3f} s to {t:.3f} s (more than {self.clock_jump_s:g} s, or '
                'back): a second /clock publisher, or a broken simulator clock'
            )
        if self.clock_fault is not None:
            return  # time stays where it was; the orchestrator ends the run
        self._last_clock_s = t
        self._last_clock_wall = now
        self.sim_time_s = max(self.sim_time_s, t)
        self.clock_time_s = t  # what /clock says, apart from what /diagnostics claim

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            values = {kv.key: _parse(kv.value) for kv in st.values}
            self.status_seen[st.name.lstrip('/')] = (time.monotonic(), self.sim_time_s)
            self.node_status[st.name] = {
                'level': st.level[0] if isinstance(st.level, bytes) else st.level,
                'message': st.message,
                **values,
            }
            if st.name.endswith('/recorder'):
                self.recorder_matched = set(filter(None, str(values.get('matched', '')).split(',')))
            if st.name.endswith('wave_sim'):
                self.sim_stats = values
                self.sim_time_s = max(self.sim_time_s, float(values.get('sim_time_s', 0.0)))
                if st.message == 'finished':
                    self.finished = True

    def spin(self, seconds: float) -> None:
        """Process callbacks for about ``seconds`` of wall time."""
        spin_for(self.executor, seconds)

    def rogue_publishers(
        self,
        expected: dict[str, set[str]],
        allow_duplicates: set[str] | None = None,
        own_pids: Collection[int] = (),
    ) -> list[str]:
        """One line per unexpected publisher on a contract topic (from the graph, by node name).

        A publisher whose node is not in ``expected[topic]`` is a rogue; so is a second publisher
        under an expected node's name (a stranger may borrow the name), except for the nodes in
        ``allow_duplicates`` (restarted: the dead process's endpoints linger until its DDS lease
        expires).

        An endpoint reported without its node's name (UNKNOWN_NODE: discovery has its participant
        but not, or no longer, the participant's node names) is judged by its participant: one seen
        before publishing under a name is that node's (at a killed process's lease expiry the
        names go first), one whose Fast DDS GUID carries the pid of a process in ``own_pids`` is
        one of the run's nodes whose names have not arrived yet (a restart). Any other stays
        UNKNOWN_NODE in the line; the caller gives it a grace.
        """
        own16 = {pid & 0xFFFF for pid in own_pids}
        out = []
        for topic, allowed in expected.items():
            names = []
            for info in self.node.get_publishers_info_by_topic(topic):
                prefix = participant_prefix(info.endpoint_gid)
                if info.node_name != UNKNOWN_NODE:
                    self.participant_names.setdefault(prefix, set()).add(info.node_name)
                    names.append(info.node_name)
                elif prefix in self.participant_names or fastdds_pid16(prefix) in own16:
                    continue  # a participant of this run's whose names come (or went) first
                else:
                    names.append(info.node_name)
            for name in sorted(set(names)):
                n = names.count(name)
                if name not in allowed:
                    out.append(
                        f'{topic} is also published by node {name!r} (only {", ".join(sorted(allowed))} may)'
                    )
                elif n > 1 and name not in (allow_duplicates or set()):
                    out.append(f'{topic} has {n} publishers named {name!r} (one expected)')
        return out

    def missing(self, cfg: Any, names: set[str]) -> list[str]:
        """What is not up yet: absent nodes, unmatched subscriptions, the start service."""
        out = missing_links(
            self.node, cfg, names, self.recorder_matched, writer_matches(self.node_status)
        )
        if not out and not self._start.service_is_ready():
            out.append('service /wave_sim/start')
        return out

    def start_sim(self, timeout_s: float) -> None:
        """Call /wave_sim/start until it starts (it answers 'not ready: …' while its own DDS
        endpoints are still matching); RuntimeError after ``timeout_s``."""
        end = time.monotonic() + timeout_s
        if not self._start.wait_for_service(timeout_sec=timeout_s):
            msg = f'/wave_sim/start not available after {timeout_s} s'
            raise RuntimeError(msg)
        while True:
            fut = self._start.call_async(Trigger.Request())
            while not fut.done():
                if time.monotonic() > end:
                    msg = f'/wave_sim/start did not answer within {timeout_s} s'
                    raise RuntimeError(msg)
                self.executor.spin_once(timeout_sec=0.05)
            res = fut.result()
            if res.success:
                return
            if not res.message.startswith('not ready') or time.monotonic() > end:
                msg = f'/wave_sim/start refused: {res.message}'
                raise RuntimeError(msg)
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
