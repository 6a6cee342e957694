"""The recorder as its own process (as the orchestrator runs it): loses nothing and closes the
bag on SIGINT/SIGTERM; after SIGKILL, recover() gives back every chunk written before the kill."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rclpy.node import Node
from rosbags.highlevel import AnyReader

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.msgdefs import message_class
from wave_bringup.bag.reader import bag_info, needs_recovery, recover_bag
from wave_bringup.bag.samples import CONTRACT_TOPICS, contract_samples, plain, wait_for
from wavecomp_common.contract import DATA_QOS

pytestmark = pytest.mark.multiprocess
TICK_S = 0.02  # 50 Hz x 10 topics = 500 messages/s (the run's default rates)


def start_recorder(out: Path, domain_id: int, log: Path) -> subprocess.Popen[bytes]:
    exe = Path(sys.prefix) / 'bin' / 'recorder_node'
    cmd = [
        str(exe) if exe.exists() else sys.executable,
        *([] if exe.exists() else ['-m', 'wave_bringup.recorder_node']),
        '--ros-args',
        '-p',
        f'output_dir:={out}',
        '-p',
        'flush_period_s:=0.5',
        '-p',
        'discovery_period_s:=0.05',
        '-p',
        'custom_data_json:=\'{"predictor": "ar"}\'',
    ]  # a YAML string
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    return subprocess.Popen(cmd, env=env, stdout=log.open('wb'), stderr=subprocess.STDOUT)


class Source:
    def __init__(self, ctx: Any) -> None:
        self.node = Node('signal_test_pub', context=ctx)
        self.pubs = {
            t: self.node.create_publisher(message_class(ty), t, DATA_QOS)
            for t, ty in CONTRACT_TOPICS.items()
        }
        self.samples = contract_samples(200, seed=11)
        self.sent = 0
        self.recorder_matched: set[str] = set()
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        from wave_bringup.bag.samples import SpinThread

        self.spin = SpinThread(ctx, self.node).__enter__()

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == '/recorder':
                kv = {k.key: k.value for k in st.values}
                self.recorder_matched = set(filter(None, kv.get('matched', '').split(',')))

    def close(self) -> None:
        self.spin.__exit__()

    def matched(self) -> bool:
        """What the orchestrator waits for: the recorder reports every topic matched."""
        return set(CONTRACT_TOPICS) <= self.recorder_matched

    def publish(
        self, ticks: int, kill_at: int | None = None, proc: subprocess.Popen[bytes] | None = None
    ) -> None:
        n = len(CONTRACT_TOPICS)
        t0 = time.perf_counter()
        for k in range(ticks):
            if kill_at is not None and k == kill_at and proc is not None:
                proc.kill()
            while time.perf_counter() < t0 + k * TICK_S:
                time.sleep(0.0005)
            for s in self.samples[self.sent : self.sent + n]:
                self.pubs[s.topic].publish(s.msg)
            self.sent += n


def contract_values(bag: Path) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {t: [] for t in CONTRACT_TOPICS}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in out:
                value = plain(reader.deserialize(raw, conn.msgtype))
                assert conn.topic != '/diagnostics' or value['status'][0]['name'] != '/recorder'
                out[conn.topic].append(value)
    return out


def sent_values(samples: list, n_ticks: int) -> dict[str, list[Any]]:
    per = len(CONTRACT_TOPICS)
    return {
        t: [plain(s.msg) for s in samples[: n_ticks * per] if s.topic == t] for t in CONTRACT_TOPICS
    }


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_and_loses_nothing(
    ros_context: Any, ros_domain_id: int, tmp_path: Path, sig: int
) -> None:
    bag = tmp_path / 'run'
    proc = start_recorder(bag, ros_domain_id, tmp_path / 'recorder.log')
    src = Source(ros_context)
    try:
        assert wait_for(src.matched, 30.0), (tmp_path / 'recorder.log').read_text()
        src.publish(50)
        time.sleep(0.5)
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == 0, (tmp_path / 'recorder.log').read_text()
    finally:
        src.close()
        if proc.poll() is None:
            proc.kill()
    assert (bag / 'metadata.yaml').is_file() and (bag / 'run_0.mcap').is_file()
    info = bag_info(bag)
    assert set(CONTRACT_TOPICS) <= set(info.counts) and info.custom_data == {'predictor': 'ar'}
    assert contract_values(bag) == sent_values(src.samples, 50)  # every message, in order


def complete_chunk_messages(path: Path) -> int:
    """Messages in the intact chunks of a (truncated) MCAP, counted without recover()."""
    n = 0
    try:
        for rec in StreamReader(
            io.BytesIO(path.read_bytes()), emit_chunks=True, validate_crcs=True
        ).records:
            if isinstance(rec, Chunk):
                n += sum(isinstance(r, Message) for r in breakup_chunk(rec, validate_crc=True))
            elif isinstance(rec, Message):
                n += 1
    except Exception:  # noqa: BLE001 - the file ends where the writer was killed
        pass
    return n


def test_sigkill_then_recover(ros_context: Any, ros_domain_id: int, tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    proc = start_recorder(bag, ros_domain_id, tmp_path / 'recorder.log')
    src = Source(ros_context)
    try:
        assert wait_for(src.matched, 30.0), (tmp_path / 'recorder.log').read_text()
        src.publish(50)  # phase 1: 1 s of traffic ...
        time.sleep(1.2)  # ... flushed by the recorder's flush timer
        src.publish(50, kill_at=25, proc=proc)  # phase 2: killed half a second in
        proc.wait(timeout=10)
    finally:
        src.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    mcap_file = bag / 'run_0.mcap'
    assert mcap_file.is_file() and not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='recover'):
        bag_info(bag)
    assert needs_recovery(bag)
    in_chunks = complete_chunk_messages(mcap_file)
    result = recover_bag(bag)
    assert result.truncated and result.messages == in_chunks
    assert (bag / 'run_0.mcap.truncated').is_file() and not needs_recovery(bag)
    info = bag_info(bag)
    assert info.message_count == in_chunks
    assert info.custom_data == {'predictor': 'ar', 'recovered': 'true'}
    got = contract_values(bag)
    # everything of phase 1 (flushed before the kill) is there, each topic a prefix of what was sent
    sent = sent_values(src.samples, 100)
    for t in CONTRACT_TOPICS:
        assert len(got[t]) >= 50, (t, len(got[t]))
        assert got[t] == sent[t][: len(got[t])], t
