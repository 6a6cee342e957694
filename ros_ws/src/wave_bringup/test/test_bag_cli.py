"""``wavecomp bag info|recover|diff``, ``wavecomp replay`` argv handling, and the benchmark helpers."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from wave_bringup.bag.bench import bench_writer, format_bench
from wave_bringup.bag.cli import bag_main
from wave_bringup.bag.diff import diff_bags
from wave_bringup.bag.errors import BagError
from wave_bringup.bag.replay import parse_remaps, replay_main
from wave_bringup.bag.samples import CONTRACT_TOPICS, cdr, contract_samples
from wave_bringup.bag.writer import BagWriter


def small_bag(directory: Path, ticks: int = 5, chunk_size: int = 256 * 1024) -> Path:
    with BagWriter(directory, custom_data={'predictor': 'ar'}, chunk_size=chunk_size) as w:
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name)
        for i, s in enumerate(contract_samples(ticks)):
            w.write(s.topic, cdr(s), 2_000_000_000 + i * 2_000_000)
    return directory


def test_bag_info_prints_like_ros2_bag_info(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = small_bag(tmp_path / 'run')
    assert bag_main(['info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == 'Files:             run_0.mcap'
    assert 'Messages:          50' in out and 'Storage id:        mcap' in out
    assert 'Duration:          0.098000000s' in out and 'ROS Distro:        jazzy' in out
    assert 'Topic: /deck/pose_predicted ' in out and '| Type: nav_msgs/msg/Path ' in out
    assert 'Count: 5 | Serialization Format: cdr' in out and 'predictor: ar' in out


def test_bag_recover_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = small_bag(tmp_path / 'run', ticks=50, chunk_size=4096)  # the first half has chunks
    data = (bag / 'run_0.mcap').read_bytes()
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed_0.mcap').write_bytes(data[: len(data) // 2])
    assert bag_main(['info', str(killed)]) == 2
    assert 'recover' in capsys.readouterr().err
    assert bag_main(['recover', str(killed)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('recovered ') and 'truncated' in out and 'Messages:' in out
    assert not out.startswith('recovered 0 ')
    assert bag_main(['recover', str(killed)]) == 0
    assert 'nothing to recover' in capsys.readouterr().out
    assert bag_main(['info', str(tmp_path / 'nothing')]) == 2
    with pytest.raises(SystemExit):
        bag_main(['explode', str(bag)])


def _bag_like(directory: Path, base: Path, change: Callable[[int, str, bytes], bytes]) -> Path:
    """small_bag(ticks=6)'s messages at other log times, each through ``change(i, topic, data)``."""
    with BagWriter(directory) as w:
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name)
        for i, s in enumerate(contract_samples(6)):
            w.write(s.topic, change(i, s.topic, cdr(s)), 7_000_000_000 + i * 3_000_000)
    return directory


def _flip_last(data: bytes) -> bytes:
    return data[:-1] + bytes([data[-1] ^ 0xFF])


def test_bag_diff_compares_the_data_topics_byte_for_byte(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same messages at other log times, and one /diagnostics message changed: identical
    (timestamps and /diagnostics are not compared). The 4th /deck/pose_filtered message changed
    by one byte: exit 1, that topic differs from index 3 on and every other is identical."""
    a = small_bag(tmp_path / 'a', ticks=6)
    n_topics = len(CONTRACT_TOPICS)
    b = _bag_like(tmp_path / 'b', a, lambda i, t, d: _flip_last(d) if t == '/diagnostics' else d)
    assert bag_main(['diff', str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert 'IDENTICAL' in out and '/diagnostics' not in out
    k = list(CONTRACT_TOPICS).index('/deck/pose_filtered') + 3 * n_topics  # its 4th message
    c = _bag_like(tmp_path / 'c', a, lambda i, t, d: _flip_last(d) if i == k else d)
    rows = {r.topic: r for r in diff_bags(a, c)}
    assert rows['/deck/pose_filtered'] == ('/deck/pose_filtered', 6, 6, 5, 3)
    assert all(r.first_difference is None for t, r in rows.items() if t != '/deck/pose_filtered')
    assert bag_main(['diff', str(a), str(c)]) == 1
    assert 'DIFFERENT' in capsys.readouterr().out
    assert bag_main(['diff', str(a), str(tmp_path / 'missing')]) == 2


def test_replay_cli(tmp_path: Path, ros_domain_id: int, capsys: pytest.CaptureFixture[str]) -> None:
    bag = small_bag(tmp_path / 'run')
    argv = [
        str(bag),
        '--rate',
        '10',
        '--clock',
        '--quiet',
        '--domain-id',
        str(ros_domain_id),
        '--topics',
        '/deck/pose_true',
        '/clock',
        '--remap',
        '/deck/pose_true:=/x',
    ]
    assert replay_main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith('replayed 5 messages on 1 topics') and '5 /clock' in out
    assert replay_main([str(bag), '--rate', '0', '--domain-id', str(ros_domain_id)]) == 2
    assert 'rate' in capsys.readouterr().err
    assert replay_main([str(bag), '--topics', '/nope', '--domain-id', str(ros_domain_id)]) == 2
    assert replay_main([str(tmp_path / 'missing'), '--domain-id', str(ros_domain_id)]) == 2
    with pytest.raises(SystemExit):
        replay_main([str(bag), '--domain-id', '999'])


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (['--start', 'nan'], 'start must be a finite number >= 0 s, got nan'),
        (['--start', 'inf'], 'start must be a finite number >= 0 s, got inf'),
        (['--delay', '-1'], 'delay must be a finite number >= 0 s, got -1.0'),
        (['--wait-for-subscribers', 'nan'], 'wait-for-subscribers must be a finite number'),
        (['--rate', 'inf'], 'rate must be a finite number > 0, got inf'),
    ],
)
def test_replay_refuses_a_time_argument_that_is_not_a_finite_duration(
    tmp_path: Path,
    ros_domain_id: int,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    message: str,
) -> None:
    """Exit 2 naming the argument (was a ValueError traceback for nan, silence for -1)."""
    bag = small_bag(tmp_path / 'run')
    assert replay_main([str(bag), *args, '--quiet', '--domain-id', str(ros_domain_id)]) == 2
    assert message in capsys.readouterr().err


def test_parse_remaps() -> None:
    assert parse_remaps(['a:=b', '/c/d:=e']) == {'/a': '/b', '/c/d': '/e'}
    with pytest.raises(BagError):
        parse_remaps(['a=b'])


def test_bench_writer_and_format() -> None:
    w = bench_writer(n_ticks=100)
    assert w['messages'] == 1000 and w['msgs_per_s'] > 1000 and w['compression_ratio'] > 1.0
    rec = {
        'tick_hz': 50.0,
        'recorded_per_s': 500.0,
        'sent': 10,
        'recorded': 10,
        'lost': 0,
        'cpu_percent': 5.0,
        'cpu_ms_per_1k_msgs': 100.0,
    }
    text = format_bench({'writer': w, 'default': rec, 'burst': dict(rec, tick_hz=500.0)})
    assert 'bag writer alone' in text and 'recorder @ default rates (50 Hz x 10)' in text
