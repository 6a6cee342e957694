"""Every bad input of issue 20 point 5 is refused with one line naming it and exit 2, no traceback.

Each case runs the real CLI in a subprocess (``python -m wave_bringup.cli ...``) and checks the
exit code, that stderr holds no traceback, and that its first line names the input (and, where
there is one, the allowed range or form). No closed-loop run is started: every refusal happens
before the graph would start. Bags are written with the project's own BagWriter.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.lock import LOCK_NAME, RecordingLock, is_being_recorded
from wave_bringup.bag.reader import recover_bag
from wave_bringup.bag.samples import CONTRACT_TOPICS, SpinThread, cdr, contract_samples, wait_for
from wave_bringup.bag.writer import BagWriter
from wave_bringup.config import build_config, parse_yaml
from wave_bringup.recorder_node import (
    EXIT_WRITE_FAILED,
    RecorderNode,
    write_failure_text,
)
from wavecomp_common.config import ConfigError

HUGE_INT = '9' * 100_000
GARBAGE = np.random.default_rng(20).bytes(4096)  # not an MCAP file
QUICK_RUN = ['--duration', '30', '--set', 'run.warmup_s=1', '--no-record', '--quiet']


def _env(domain_id: int | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        AMENT_PREFIX_PATH=sys.prefix,
        ROS_DISTRO='jazzy',
        RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        MPLBACKEND='Agg',
    )
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


def wavecomp(args: Sequence[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, '-m', 'wave_bringup.cli', *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def assert_refused(proc: subprocess.CompletedProcess[str], *names: str, code: int = 2) -> str:
    """Exit ``code``, no traceback, and the first stderr line names every one of ``names``."""
    assert 'Traceback' not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines, f'nothing on stderr (rc {proc.returncode}); stdout: {proc.stdout[-2000:]}'
    first = lines[0]
    assert proc.returncode == code, (proc.returncode, proc.stderr[-3000:])
    for name in names:
        assert name in first, f'{name!r} not in the first stderr line: {first!r}'
    return first


def small_bag(directory: Path, ticks: int = 20) -> Path:
    """A closed bag of the contract topics (one chunk: a half file holds no intact message)."""
    with BagWriter(directory, custom_data={'predictor': 'ar'}) as w:
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name)
        for i, s in enumerate(contract_samples(ticks)):
            w.write(s.topic, cdr(s), 2_000_000_000 + i * 2_000_000)
    return directory


def _mount_tmpfs(path: Path, options: str) -> None:
    """Mount a tmpfs at ``path`` or skip the test saying why."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        proc = subprocess.run(
            ['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)],
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError as exc:
        pytest.skip(f'cannot run mount ({exc}): a tmpfs is needed for this test')
    if proc.returncode != 0:
        pytest.skip(f'mount -t tmpfs not permitted here ({proc.stderr.strip()})')


def _umount(path: Path) -> None:
    subprocess.run(['umount', '-l', str(path)], capture_output=True, check=False)


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Any]:
    """``tmpfs(options) -> mount point``: tmpfs mounts, unmounted after the test."""
    mounted: list[Path] = []

    def make(options: str) -> Path:
        path = tmp_path / f'mnt{len(mounted)}'
        _mount_tmpfs(path, options)
        mounted.append(path)
        return path

    yield make
    for path in reversed(mounted):
        _umount(path)


# -- 1. --config: a binary file, a directory, a missing file ------------------------------------


@pytest.mark.parametrize('command', ['run', 'config'])
@pytest.mark.parametrize('kind', ['binary', 'directory', 'missing'])
def test_a_config_that_is_no_yaml_file_is_refused_by_name(
    tmp_path: Path, command: str, kind: str
) -> None:
    config = tmp_path / f'config_{kind}'
    if kind == 'binary':
        config.write_bytes(b'\x7fELF\x02\x01\x01\x00' + bytes(range(256)) * 4)
    elif kind == 'directory':
        config.mkdir()
    out = tmp_path / 'runs'
    extra = ['--out', str(out), *QUICK_RUN] if command == 'run' else []
    proc = wavecomp([command, '--config', str(config), *extra], tmp_path)
    first = assert_refused(proc, str(config))
    assert {'binary': 'not a text file', 'directory': 'is a directory', 'missing': 'not found'}[
        kind
    ] in first
    assert not out.exists(), 'nothing may be written on a config error'


# -- 2. --set values and YAML values --------------------------------------------------------------


@pytest.mark.parametrize(
    ('item', 'words'),
    [
        ('run.seed=[1', ['--set', 'run.seed=[1', 'not valid YAML']),
        (f'run.seed={HUGE_INT}', ['--set', 'run.seed=999', 'an integer of 100000 digits']),
        ('run.seed=' + '9' * 40, ['run.seed', 'out of range', 'allowed [0, 2147483647]']),
        ('run.duration_s=1e400', ['run.duration_s', 'finite', 'allowed [0.0, 86400.0] s']),
        ('run.seed', ['--set', 'section.key=value', "'run.seed'"]),
    ],
    ids=['invalid_yaml', 'huge_integer', 'int_out_of_range', 'float_overflow', 'no_equals'],
)
def test_a_bad_set_value_is_refused_by_name(tmp_path: Path, item: str, words: list[str]) -> None:
    proc = wavecomp(['config', '--set', item], tmp_path)
    first = assert_refused(proc, *words)
    assert len(first) < 400, 'a 100 000-digit value must not be echoed'


@pytest.mark.parametrize(
    ('text', 'value'), [('1e3', 1000.0), ('1.5e-3', 0.0015), ('-2E4', -20000.0), ('+1E+2', 100.0)]
)
def test_exponent_floats_are_numbers_not_strings(text: str, value: float) -> None:
    """PyYAML's YAML 1.1 resolver reads '1e3' as a string; configs use YAML 1.2 floats."""
    parsed = parse_yaml(f'x: {text}')['x']
    assert isinstance(parsed, float) and parsed == value


def test_set_with_an_exponent_float_configures_a_number(tmp_path: Path) -> None:
    proc = wavecomp(['config', '--set', 'run.duration_s=1e3'], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert yaml.safe_load(proc.stdout)['run']['duration_s'] == 1000.0


def test_a_duplicate_key_in_a_config_file_is_refused_naming_the_key(tmp_path: Path) -> None:
    config = tmp_path / 'dup.yaml'
    config.write_text('run:\n  seed: 1\n  duration_s: 60.0\n  seed: 2\n')
    proc = wavecomp(['config', '--config', str(config)], tmp_path)
    assert_refused(proc, str(config), "duplicate key 'seed'", 'line 4', 'first on line 2')


def test_an_integer_beyond_the_float_range_is_a_range_error_not_an_overflow() -> None:
    """A float parameter given a 400-digit integer (from Python, not YAML): named, no OverflowError."""
    with pytest.raises(ConfigError, match=r'run\.duration_s: an integer of 401 digits is out of'):
        build_config({'run': {'duration_s': 10**400}})
    with pytest.raises(ConfigError, match=r'run\.seed: an integer of 5001 digits is out of range'):
        build_config({'run': {'seed': 10**5000}})


# -- 3. an unwritable --out -------------------------------------------------------------------------


@pytest.mark.parametrize('kind', ['regular_file', 'below_a_file', 'proc', 'read_only'])
def test_an_unwritable_out_is_refused_before_the_run(tmp_path: Path, tmpfs: Any, kind: str) -> None:
    if kind in ('regular_file', 'below_a_file'):
        (tmp_path / 'afile').write_text('x')
        out = tmp_path / 'afile' if kind == 'regular_file' else tmp_path / 'afile' / 'runs'
        reason = 'not a directory'
    elif kind == 'proc':
        out, reason = Path('/proc'), 'ENOENT'
    else:
        out, reason = tmpfs('ro,size=64k') / 'runs', 'EROFS'
    proc = wavecomp(['run', '--out', str(out), *QUICK_RUN], tmp_path)
    assert_refused(proc, '--out', str(out), reason)


# -- 4. an unterminated quote in --launch-prefix ----------------------------------------------------


@pytest.mark.parametrize(
    ('prefix', 'why'),
    [('wave_sim=nice "', 'no closing quotation'), ('wave_sim=nice \\', 'no escaped character')],
)
def test_a_launch_prefix_that_shlex_cannot_split_is_refused(
    tmp_path: Path, prefix: str, why: str
) -> None:
    out = tmp_path / 'runs'
    proc = wavecomp(['run', '--out', str(out), '--launch-prefix', prefix, *QUICK_RUN], tmp_path)
    assert_refused(proc, '--launch-prefix', 'wave_sim=nice', why)
    assert not out.exists()


# -- 5. bags: replay, info, recover ---------------------------------------------------------------


@pytest.mark.parametrize(
    ('kind', 'why'),
    [
        ('empty', 'empty file'),
        ('garbage', 'not an MCAP file'),
        ('missing', 'no bag at'),
        ('empty_directory', 'no metadata.yaml and no .mcap file'),
    ],
)
def test_replay_of_a_bag_that_is_not_one_is_refused(tmp_path: Path, kind: str, why: str) -> None:
    path = tmp_path / ('bag' if kind == 'empty_directory' else f'{kind}.mcap')
    if kind == 'empty':
        path.write_bytes(b'')
    elif kind == 'garbage':
        path.write_bytes(GARBAGE)
    elif kind == 'empty_directory':
        path.mkdir()
    proc = wavecomp(['replay', str(path), '--quiet'], tmp_path)
    assert_refused(proc, 'wavecomp replay', str(path), why)


@pytest.mark.parametrize(
    ('damage', 'why'),
    [
        ('truncated', 'truncated'),
        ('garbage', 'not an MCAP file'),
        ('empty', 'empty file'),
    ],
)
def test_bag_info_checks_the_file_not_only_metadata_yaml(
    tmp_path: Path, damage: str, why: str
) -> None:
    bag = small_bag(tmp_path / 'run')
    storage = bag / 'run_0.mcap'
    data = storage.read_bytes()
    storage.write_bytes(
        {'truncated': data[: len(data) // 2], 'garbage': GARBAGE, 'empty': b''}[damage]
    )
    proc = wavecomp(['bag', 'info', str(bag)], tmp_path)
    first = assert_refused(proc, str(storage), 'damaged', why)
    assert 'metadata.yaml lists 200 messages' in first
    assert 'Messages:' not in proc.stdout


def test_bag_info_refuses_a_file_whose_count_disagrees_with_metadata_yaml(tmp_path: Path) -> None:
    """The issue's case: metadata.yaml claimed 8745 messages, the .mcap held 4295."""
    bag = small_bag(tmp_path / 'run')
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 200', 'message_count: 8745'))
    proc = wavecomp(['bag', 'info', str(bag)], tmp_path)
    assert_refused(proc, str(bag / 'run_0.mcap'), 'holds 200 messages', 'lists 8745')


@pytest.mark.parametrize('damage', ['truncated_in_first_chunk', 'garbage', 'empty'])
def test_bag_recover_with_nothing_to_recover_fails_and_leaves_the_bag(
    tmp_path: Path, damage: str
) -> None:
    bag = small_bag(tmp_path / 'run')
    storage = bag / 'run_0.mcap'
    data = storage.read_bytes()
    broken = {
        'truncated_in_first_chunk': data[: len(data) // 2],
        'garbage': GARBAGE,
        'empty': b'',
    }[damage]
    storage.write_bytes(broken)
    before = sorted(p.name for p in bag.iterdir())
    proc = wavecomp(['bag', 'recover', str(bag)], tmp_path)
    assert_refused(proc, str(storage), 'nothing to recover', 'left as it is')
    assert 'recovered 0 messages' not in proc.stdout
    assert sorted(p.name for p in bag.iterdir()) == before
    assert storage.read_bytes() == broken


def test_bag_recover_refuses_while_a_recorder_holds_the_lock(tmp_path: Path) -> None:
    bag = small_bag(tmp_path / 'run')
    storage = bag / 'run_0.mcap'
    data = storage.read_bytes()
    storage.write_bytes(data[: len(data) // 2])  # what a live recorder's file looks like
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    with RecordingLock(bag):  # as the recorder holds it while it writes
        assert is_being_recorded(bag)
        proc = wavecomp(['bag', 'recover', str(bag)], tmp_path)
        assert_refused(proc, str(bag), 'a recorder is still writing this bag', LOCK_NAME)
        with pytest.raises(BagError, match='still writing'):
            recover_bag(bag)
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before, 'nothing touched'
    assert not is_being_recorded(bag) and not (bag / LOCK_NAME).exists()


def test_bag_recover_proceeds_after_the_recorder_died_and_removes_its_stale_lock(
    tmp_path: Path,
) -> None:
    bag = tmp_path / 'run'
    with BagWriter(bag, chunk_size=2048) as w:  # many chunks: the first half holds messages
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name)
        for i, s in enumerate(contract_samples(40)):
            w.write(s.topic, cdr(s), 2_000_000_000 + i * 2_000_000)
    data = (bag / 'run_0.mcap').read_bytes()
    (bag / 'run_0.mcap').write_bytes(data[: len(data) // 2])
    (bag / LOCK_NAME).touch()  # left by a SIGKILLed recorder: the file, no lock
    proc = wavecomp(['bag', 'recover', str(bag)], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith('recovered ') and not proc.stdout.startswith('recovered 0 ')
    assert not (bag / LOCK_NAME).exists()


def _recorder(ctx: Any, out: Path, **params: Any) -> RecorderNode:
    from rclpy.parameter import Parameter

    values: dict[str, Any] = {
        'output_dir': str(out),
        'diagnostics_period_s': 60.0,
        'discovery_period_s': 0.05,
        **params,
    }
    return RecorderNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )


def test_the_recorder_holds_the_lock_while_it_writes(ros_context: Any, tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    rec = _recorder(ros_context, bag)
    try:
        assert is_being_recorded(bag) and (bag / LOCK_NAME).exists()
        with pytest.raises(BagError, match='a recorder is still writing this bag'):
            recover_bag(bag)
        with pytest.raises(ConfigError, match='still writing'):  # a second recorder: refused
            _recorder(ros_context, bag, bag_name='other')
    finally:
        rec.close()
        rec.destroy_node()
    assert not is_being_recorded(bag) and not (bag / LOCK_NAME).exists()
    assert (bag / 'metadata.yaml').is_file()


# -- 6. predict-eval: absurd sizes and overflowing values --------------------------------------------


def _csv(path: Path, t: np.ndarray, y: np.ndarray) -> Path:
    np.savetxt(path, np.c_[t, y], delimiter=',', header='t_s,heave_m', comments='')
    return path


@pytest.mark.parametrize(
    ('case', 'words'),
    [
        ('csv_step_1e-12', ['t_s step', '1e-12 s is out of range', 'allowed [0.001, 600] s']),
        ('csv_value_1e300', ['line 52, column heave_m', '1e+300', 'allowed |value| <= 1e+06']),
        ('csv_value_nan', ['line 7, column heave_m', 'nan', 'allowed']),
        ('synthetic_rate_1e12', ['rate_hz', '1e-12 s is out of range', 'allowed [0.001, 600] s']),
        ('synthetic_duration_1e12', ['duration_s', 'samples is too many', 'at most 20000000']),
        ('resample_1e12', ['resample_hz', '1e-12 s is out of range', 'allowed [0.001, 600] s']),
        ('horizon_1e300', ['horizons', '1e+300 s is out of range', 'allowed (0, 3600] s']),
        ('horizon_past_the_record', ['no forecast could be scored', 'horizons 100 s']),
    ],
)
def test_predict_eval_refuses_absurd_sizes_and_values(
    tmp_path: Path, case: str, words: list[str]
) -> None:
    t = np.arange(400) * 0.1
    y = np.sin(t)
    args: list[str] = ['--input', str(_csv(tmp_path / 'ok.csv', t, y))]
    if case == 'csv_step_1e-12':
        args = ['--input', str(_csv(tmp_path / 'fast.csv', np.arange(200) * 1e-12, y[:200]))]
    elif case.startswith('csv_value'):
        y = y.copy()
        y[50 if case == 'csv_value_1e300' else 5] = 1e300 if case == 'csv_value_1e300' else np.nan
        args = ['--input', str(_csv(tmp_path / 'big.csv', t, y))]
    elif case == 'synthetic_rate_1e12':
        args = ['--synthetic', 'beaufort_4', '--rate-hz', '1e12']
    elif case == 'synthetic_duration_1e12':
        args = ['--synthetic', 'beaufort_4', '--duration-s', '1e12']
    elif case == 'resample_1e12':
        args += ['--resample-hz', '1e12']
    elif case == 'horizon_1e300':
        args += ['--horizons', '1e300']
    elif case == 'horizon_past_the_record':
        args += ['--horizons', '100']
    proc = wavecomp(['predict-eval', *args, '--predictor', 'persistence', '--quiet'], tmp_path)
    first = assert_refused(proc, 'predict-eval: error', *words)
    assert 'nan' not in proc.stdout
    if case.startswith('csv'):
        assert args[1] in first


# -- 7. a full disk while recording -------------------------------------------------------------------


def test_a_write_failure_is_named_by_its_cause() -> None:
    exc = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    text = write_failure_text(exc, '/runs/r1/r1_0.mcap')
    assert 'no space left on device (ENOSPC)' in text and '/runs/r1/r1_0.mcap' in text
    assert 'wavecomp bag recover /runs/r1' in text


def test_a_recorder_started_on_a_full_disk_exits_naming_enospc(
    tmp_path: Path, tmpfs: Any, ros_domain_id: int
) -> None:
    disk = tmpfs('size=64k')
    with open(disk / 'fill', 'wb', buffering=0) as f:  # fill the disk to the last block
        try:
            while True:
                f.write(b'\0' * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'wave_bringup.recorder_node',
            '--ros-args',
            '-p',
            f'output_dir:={disk / "bag"}',
        ],
        env=_env(ros_domain_id),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == EXIT_WRITE_FAILED, proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert 'no space left on device (ENOSPC)' in proc.stderr.strip().splitlines()[-1]
    assert not is_being_recorded(disk / 'bag')


def test_a_disk_that_fills_while_recording_stops_the_recorder_naming_enospc(
    ros_context: Any, tmp_path: Path, tmpfs: Any
) -> None:
    from rclpy.node import Node
    from std_msgs.msg import String

    from wavecomp_common.contract import DATA_QOS

    disk = tmpfs('size=256k')
    bag = disk / 'bag'
    # every message its own chunk, straight to the file: the disk fills after ~30 messages
    rec = _recorder(ros_context, bag, flush_period_s=0.0, chunk_size_bytes=1024)
    pub_node = Node('filler', context=ros_context)
    pub = pub_node.create_publisher(String, '/filler', DATA_QOS)
    rng = np.random.default_rng(1)
    try:
        with SpinThread(ros_context, rec):
            assert wait_for(lambda: rec.matched_publishers().get('/filler', 0) > 0, 20.0)
            for _ in range(400):
                if rec.write_failure is not None or not ros_context.ok():
                    break
                pub.publish(String(data=rng.bytes(8192).hex()))
                wait_for(lambda: rec.write_failure is not None, 0.01)
            assert wait_for(lambda: rec.write_failure is not None, 20.0), 'the disk never filled'
        assert not ros_context.ok(), 'a failed write shuts the recorder down'
    finally:
        rec.close()
        pub_node.destroy_node()
        rec.destroy_node()
    assert 'no space left on device (ENOSPC)' in rec.write_failure
    assert str(bag) in rec.write_failure
    assert rec.write_errors >= 1
    assert not is_being_recorded(bag)


def test_output_into_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    """`wavecomp bag info BAG | head -0`: the reader is gone before the first line; the CLI stops
    writing with exit 141 (128 + SIGPIPE) and no BrokenPipeError traceback."""
    bag = small_bag(tmp_path / 'bag')
    r, w = os.pipe()
    os.close(r)  # the reader has left before anything is written
    try:
        proc = subprocess.run(
            [sys.executable, '-m', 'wave_bringup.cli', 'bag', 'info', str(bag)],
            cwd=tmp_path,
            env=_env(),
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            timeout=300,
            check=False,
        )
    finally:
        os.close(w)
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert proc.returncode == 141, (proc.returncode, proc.stderr)


def test_a_yaml_alias_bomb_or_deep_nesting_is_refused_at_once(tmp_path: Path) -> None:
    """365 bytes of nested aliases expand to ~10^9 items (the probe saw 1 GiB and no answer);
    thousands of nested brackets exhaust the constructor's recursion: both are refused by name."""
    bomb = ['run:', '  seed: 1', 'a: &a [' + ','.join(['"lol"'] * 9) + ']']
    for prev, name in zip('abcdefgh', 'bcdefghi'):
        bomb.append(f'{name}: &{name} [' + ','.join([f'*{prev}'] * 9) + ']')
    (tmp_path / 'bomb.yaml').write_text('\n'.join(bomb) + '\n')
    (tmp_path / 'deep.yaml').write_text('run: ' + '[' * 5000 + ']' * 5000 + '\n')
    first = assert_refused(wavecomp(['config', '--config', 'bomb.yaml'], tmp_path), 'bomb.yaml')
    assert 'aliases (and anchors) are not allowed' in first
    first = assert_refused(wavecomp(['config', '--config', 'deep.yaml'], tmp_path), 'deep.yaml')
    assert 'nested more than 32 levels deep' in first
    deep_set = 'run.seed=' + '[' * 3000 + ']' * 3000
    first = assert_refused(wavecomp(['config', '--set', deep_set], tmp_path), '--set')
    assert 'nested more than 32 levels deep' in first


@pytest.mark.parametrize(
    ('text', 'value'),
    [('true', True), ('False', False), ('OFF', 'OFF'), ('on', 'on'), ('yes', 'yes'), ('n', 'n')],
)
def test_only_true_and_false_are_booleans(text: str, value: object) -> None:
    """YAML 1.2 booleans: run.discovery_range=OFF is the ROS value 'OFF', not False."""
    parsed = parse_yaml(f'x: {text}')['x']
    assert parsed == value and type(parsed) is type(value)


def test_discovery_range_off_and_a_yes_for_a_bool(tmp_path: Path) -> None:
    ok = wavecomp(['config', '--set', 'run.discovery_range=OFF'], tmp_path)
    assert ok.returncode == 0 and "discovery_range: 'OFF'" in ok.stdout, ok.stderr
    assert_refused(wavecomp(['config', '--set', 'run.record=yes'], tmp_path), 'run.record', 'yes')


@pytest.mark.parametrize('command', ['bag info', 'replay'])
def test_a_bag_whose_metadata_yaml_is_binary_is_refused(tmp_path: Path, command: str) -> None:
    """metadata.yaml overwritten with non-UTF-8 bytes (0xb1 cannot start a UTF-8 sequence): exit 2
    naming the file (was a UnicodeDecodeError traceback with exit 1)."""
    bag = small_bag(tmp_path / 'run')
    (bag / 'metadata.yaml').write_bytes(b'\xb1\xff\xfe' + GARBAGE)
    argv = ['bag', 'info', str(bag)] if command == 'bag info' else ['replay', str(bag), '--quiet']
    proc = wavecomp(argv, tmp_path)
    assert_refused(proc, str(bag / 'metadata.yaml'), 'not a rosbag2 metadata file', 'not UTF-8')
