"""`wavecomp run` as a user's shell, a CI cancel or a hostile process on its domain treats it.

Each test starts the real CLI as its own process group and checks what is left afterwards by
scanning /proc for processes whose command line names the run directory (every node is started
with its params file inside it) and by the pids of the nodes seen while the run was going.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from wave_bringup.bag.reader import needs_recovery

pytestmark = pytest.mark.multiprocess

WAVECOMP = [sys.executable, '-m', 'wave_bringup.cli']
#: the issue's bound for "no process of the run left" after the orchestrator is gone [s]
GONE_WITHIN_S = 5.0


def run_processes(run_dir: Path) -> dict[int, str]:
    """Live (not zombie) processes whose command line names ``run_dir``: pid → command line."""
    out: dict[int, str] = {}
    key = str(run_dir) + '/'
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
            state = (d / 'stat').read_text().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if key in cmd and state != 'Z':
            out[int(d.name)] = cmd
    return out


def wait_gone(run_dir: Path, timeout_s: float) -> dict[int, str]:
    """Poll until no process of the run is left or ``timeout_s`` passed; what is left."""
    end = time.monotonic() + timeout_s
    left = run_processes(run_dir)
    while left and time.monotonic() < end:
        time.sleep(0.1)
        left = run_processes(run_dir)
    return left


def _default_stop_signals() -> None:
    """In the child before exec: SIGINT, SIGHUP and SIGTERM at their defaults. A suite started
    from `nohup` or as a background job passes them on ignored, and `wavecomp run` rightly keeps
    a signal it was started ignoring (test_orchestrator_checks.py): without this the signal tests
    would test the shell the suite was started from."""
    for sig in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def start_run(
    out: Path, run_id: str, *extra: str, duration_s: float = 60.0
) -> subprocess.Popen[str]:
    """`wavecomp run` (by default 60 s of sim, more than any test waits) in its own group, with
    the stop signals at their defaults."""
    return subprocess.Popen(
        [
            *WAVECOMP,
            'run',
            '--duration',
            str(duration_s),
            '--set',
            'run.warmup_s=1',
            '--no-report',
            '--quiet',
            '--out',
            str(out),
            '--run-id',
            run_id,
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_default_stop_signals,
    )


def wait_running(proc: subprocess.Popen[str], run_dir: Path, timeout_s: float = 120.0) -> None:
    """Until the orchestrator follows the run (usage.csv is written when following starts)."""
    end = time.monotonic() + timeout_s
    while not (run_dir / 'usage.csv').exists():
        if proc.poll() is not None:
            pytest.fail(f'run ended before it started (rc {proc.returncode}): {proc.stderr.read()}')
        if time.monotonic() > end:
            proc.kill()
            pytest.fail(f'run not started after {timeout_s} s')
        time.sleep(0.1)
    time.sleep(1.5)  # some sim time, so there is data in the bag


def domain_free(run_dir: Path) -> bool:
    """True if the run's ROS domain lease is free (nobody holds its flock)."""
    did = yaml.safe_load((run_dir / 'config.yaml').read_text())['_resolved']['ros_domain_id']
    path = Path(tempfile.gettempdir()) / 'wavecomp_domains' / f'{did}.lock'
    fd = os.open(path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    finally:
        os.close(fd)


def node_pid(run_dir: Path, module: str) -> int:
    """The pid of the node process running ``module`` in this run."""
    pids = [pid for pid, cmd in run_processes(run_dir).items() if f' {module} ' in f'{cmd} ']
    assert len(pids) == 1, (module, run_processes(run_dir))
    return pids[0]


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_stop_signal_is_an_orderly_stop(tmp_path: Path, sig: signal.Signals) -> None:
    """SIGTERM, SIGHUP and SIGINT: nodes stopped, bag closed, metrics.json with the cause,
    exit 128 + N, the cause on the first stdout line, no traceback, nothing left running."""
    run_dir = tmp_path / 'sig'
    proc = start_run(tmp_path, 'sig')
    wait_running(proc, run_dir)
    pids = set(run_processes(run_dir))
    assert len(pids) == 5, run_processes(run_dir)  # recorder, sim, filter, predictor, controller
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (proc.returncode, stderr[-2000:])
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert stdout.splitlines()[0].endswith(f'FAILED (exit {128 + sig}): interrupted by {sig.name}')
    m = json.loads((run_dir / 'metrics.json').read_text())
    assert m['exit_code'] == 128 + sig and m['fault'] == f'interrupted by {sig.name}'
    assert all(code is not None for code in m['exit_codes'].values()), m['exit_codes']
    assert not needs_recovery(run_dir), 'the bag was not closed'
    assert not run_processes(run_dir)
    assert not [p for p in pids if Path(f'/proc/{p}').exists() and _state(p) != 'Z']
    assert domain_free(run_dir)


def _state(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return ''


def test_sigkill_of_the_orchestrator_leaves_no_node_and_the_lease_until_the_last_exits(
    tmp_path: Path,
) -> None:
    """After SIGKILL of `wavecomp run` every node sees its lifeline close and stops (the recorder
    closing its bag); a node that cannot run yet (SIGSTOPped) keeps the domain leased until it
    too has gone."""
    run_dir = tmp_path / 'kill'
    proc = start_run(tmp_path, 'kill')
    wait_running(proc, run_dir)
    frozen = node_pid(run_dir, 'stewart_controller.stewart_controller_node')
    os.kill(frozen, signal.SIGSTOP)
    os.killpg(proc.pid, signal.SIGKILL)  # the orchestrator's group: it alone (nodes have their own)
    proc.communicate(timeout=30)
    end = time.monotonic() + GONE_WITHIN_S
    while set(run_processes(run_dir)) - {frozen} and time.monotonic() < end:
        time.sleep(0.1)
    assert set(run_processes(run_dir)) == {frozen}, run_processes(run_dir)
    assert not domain_free(run_dir), 'the lease was freed while a node of the run still lives'
    os.kill(frozen, signal.SIGCONT)
    left = wait_gone(run_dir, GONE_WITHIN_S)
    assert not left, left
    assert domain_free(run_dir)
    assert not needs_recovery(run_dir), 'the recorder did not close its bag'
    assert not (run_dir / 'metrics.json').exists()  # nobody could write it: the orchestrator died


def test_sigkill_during_start_up_leaves_no_orphan(tmp_path: Path) -> None:
    """SIGKILL of `wavecomp run` while its nodes are still importing and building: they watch
    their lifeline from their first import of wavecomp_common and exit at once."""
    run_dir = tmp_path / 'early'
    proc = start_run(tmp_path, 'early')
    end = time.monotonic() + 120.0
    while not run_processes(run_dir) and time.monotonic() < end:
        time.sleep(0.05)
    assert run_processes(run_dir), 'no node was started'
    time.sleep(0.5)  # some are importing, some may be building their node
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    left = wait_gone(run_dir, GONE_WITHIN_S)
    assert not left, left
    assert domain_free(run_dir)
    for log in (run_dir / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(errors='replace'), log.name


def test_sigkill_of_the_orchestrator_stops_an_external_predictor_too(tmp_path: Path) -> None:
    """An external predictor node (any language: here the example rclpy node, which knows nothing
    of the lifeline) is stopped by its guard (wavecomp_common.guard) when `wavecomp run` is killed;
    nothing of the run is left and the domain is free."""
    run_dir = tmp_path / 'ext_kill'
    example = Path(__file__).resolve().parents[1] / 'examples' / 'external_predictor'
    cmd = f'{sys.executable} {example / "trend_predictor_node.py"}'
    proc = start_run(tmp_path, 'ext_kill', '--predictor-command', cmd)
    wait_running(proc, run_dir)
    external = [pid for pid, c in run_processes(run_dir).items() if 'trend_predictor_node' in c]
    guards = [pid for pid, c in run_processes(run_dir).items() if 'wavecomp_common.guard' in c]
    assert len(external) == 1 and len(guards) == 1, run_processes(run_dir)
    os.killpg(proc.pid, signal.SIGKILL)  # the orchestrator's group: the guard has its own session
    proc.communicate(timeout=30)
    left = wait_gone(run_dir, GONE_WITHIN_S)
    assert not left, left
    assert domain_free(run_dir)


def test_a_stopped_predictor_is_detected_and_named(tmp_path: Path) -> None:
    """SIGSTOP of the predictor: the run ends with exit 1 naming it, nothing left running."""
    run_dir = tmp_path / 'stopped'
    proc = start_run(tmp_path, 'stopped')
    wait_running(proc, run_dir)
    os.kill(node_pid(run_dir, 'wave_predictor'), signal.SIGSTOP)
    stdout, stderr = proc.communicate(timeout=90)
    assert proc.returncode == 1, stderr[-2000:]
    first = stdout.splitlines()[0]
    assert 'FAILED (exit 1): node predictor' in first and 'is stopped' in first, first
    assert 'Traceback' not in stderr
    assert not wait_gone(run_dir, GONE_WITHIN_S)


ROGUE = textwrap.dedent(
    """
    import sys, time
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    domain, topic = int(sys.argv[1]), sys.argv[2]
    rclpy.init(domain_id=domain)
    node = rclpy.create_node('intruder')
    last = [Time()]
    node.create_subscription(Clock, '/clock', lambda m: last.__setitem__(0, m.clock),
                             qos_profile_sensor_data)
    if topic == '/stewart/leg_command':
        pub = node.create_publisher(JointTrajectory, topic, 10)
        def make():
            m = JointTrajectory(joint_names=[f'leg_{i}' for i in range(1, 7)])
            m.header.stamp = last[0]
            m.points = [JointTrajectoryPoint(positions=[50.0] * 6)]
            return m
    elif topic == '/deck/pose_filtered':
        pub = node.create_publisher(PoseStamped, topic, 10)
        def make():
            m = PoseStamped()
            m.header.stamp, m.header.frame_id = last[0], 'world'
            m.pose.position.z, m.pose.orientation.w = 1e4, 1.0
            return m
    elif topic == '/diagnostics':  # a forged 'finished' of the simulator, with clean counters
        pub = node.create_publisher(DiagnosticArray, topic, 10)
        def make():
            st = DiagnosticStatus(name='/wave_sim', message='finished', hardware_id='wave_sim')
            st.values = [KeyValue(key='sim_time_s', value='60.0'),
                         KeyValue(key='commands_out_of_limits', value='0')]
            return DiagnosticArray(status=[st])
    else:
        pub = node.create_publisher(Clock, topic, 10)
        def make():
            c = Clock()
            c.clock.sec = last[0].sec + 1000
            return c
    end = time.monotonic() + 60
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        pub.publish(make())
    """
)


@pytest.mark.parametrize(
    'topic', ['/stewart/leg_command', '/deck/pose_filtered', '/clock', '/diagnostics']
)
def test_a_rogue_publisher_on_the_runs_domain_ends_the_run_naming_it(
    tmp_path: Path, topic: str
) -> None:
    """Another process publishes commands, poses or /clock on the run's domain: exit 1, the
    first line names the topic (the rogue publisher, or for /clock possibly the jump first)."""
    run_dir = tmp_path / 'rogue'
    proc = start_run(tmp_path, 'rogue')
    wait_running(proc, run_dir)
    did = yaml.safe_load((run_dir / 'config.yaml').read_text())['_resolved']['ros_domain_id']
    env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rogue = subprocess.Popen(
        [sys.executable, '-c', ROGUE, str(did), topic], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        stdout, stderr = proc.communicate(timeout=90)
    finally:
        rogue.kill()
        rogue.communicate()
    assert proc.returncode == 1, (stdout, stderr[-2000:])
    first = stdout.splitlines()[0]
    assert 'FAILED (exit 1):' in first, first
    if topic == '/diagnostics':  # named as a rogue, or its early 'finished' seen as forged
        assert topic in first or 'forged wave_sim status' in first, first
    else:
        assert topic in first, first
    if topic not in ('/clock', '/diagnostics'):
        assert "node 'intruder'" in first, first
    m = json.loads((run_dir / 'metrics.json').read_text())
    assert m['fault'] in first
    assert 'Traceback' not in stderr
    assert not wait_gone(run_dir, GONE_WITHIN_S)


def test_rogue_commands_never_reach_the_physics_and_fail_the_run(tmp_path: Path) -> None:
    """With the publisher check off, a stranger's 50 m leg commands are refused by wave_sim
    (counted, legs held): the run finishes but exits 4 saying how many, never 0."""
    run_dir = tmp_path / 'unsafe'
    # 20 s of sim (about 8 s of wall): the intruder's process must start, discover the graph and
    # publish while the run still goes on; 8 s was missed once on a loaded machine (exit 0)
    proc = start_run(tmp_path, 'unsafe', '--set', 'run.check_publishers=false', duration_s=20.0)
    wait_running(proc, run_dir)
    did = yaml.safe_load((run_dir / 'config.yaml').read_text())['_resolved']['ros_domain_id']
    env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rogue = subprocess.Popen(
        [sys.executable, '-c', ROGUE, str(did), '/stewart/leg_command'],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        rogue.kill()
        rogue.communicate()
    assert proc.returncode == 4, (stdout, stderr[-2000:])
    m = json.loads((run_dir / 'metrics.json').read_text())
    refused = m['sim_stats']['commands_out_of_limits']
    assert refused > 0
    first = stdout.splitlines()[0]
    assert first.endswith(
        f'FAILED (exit 4): {refused} leg commands out of limits reached wave_sim '
        '(rejected there, last good held)'
    ), first
    # what the legs did: the joint states never leave the stroke
    from rosbags.highlevel import AnyReader

    from wave_bringup.config import load_config

    geom = load_config(None, {}).geometry  # the run used the default geometry
    with AnyReader([run_dir]) as r:
        conns = [c for c in r.connections if c.topic == '/stewart/joint_states']
        lengths = [list(r.deserialize(raw, c.msgtype).position) for c, _t, raw in r.messages(conns)]
    assert lengths and all(
        geom.leg_min_m - 1e-9 <= x <= geom.leg_max_m + 1e-9 for row in lengths for x in row
    )
    assert not wait_gone(run_dir, GONE_WITHIN_S)


def test_run_id_must_be_one_path_component(tmp_path: Path) -> None:
    """`--run-id ../x` (or an absolute path) is refused with exit 2 before anything is written."""
    out = tmp_path / 'runs'
    for bad in ('../escaped', '/tmp/abs', 'a/b', '..', '.hidden'):
        r = subprocess.run(
            [*WAVECOMP, 'run', '--duration', '30', '--out', str(out), '--run-id', bad],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2, (bad, r.stderr)
        assert f'--run-id {bad!r}' in r.stderr.splitlines()[0], r.stderr
        assert 'Traceback' not in r.stderr
    assert not out.exists() or not any(out.iterdir())
    assert sorted(p.name for p in tmp_path.iterdir()) == (['runs'] if out.exists() else [])


def test_an_existing_run_directory_is_refused_untouched(tmp_path: Path) -> None:
    """A run never overwrites another: an existing --run-id is refused before a domain is
    leased, and the directory's files are left as they were."""
    old = tmp_path / 'taken'
    (old / 'logs').mkdir(parents=True)
    (old / 'config.yaml').write_text('mine\n')
    (old / 'metrics.json').write_text('{"mine": true}\n')
    before = {p: p.read_bytes() for p in old.rglob('*') if p.is_file()}
    r = subprocess.run(
        [*WAVECOMP, 'run', '--duration', '30', '--out', str(tmp_path), '--run-id', 'taken'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert 'taken exists' in r.stderr.splitlines()[0], r.stderr
    assert {p: p.read_bytes() for p in old.rglob('*') if p.is_file()} == before
    assert sorted(p.name for p in old.iterdir()) == ['config.yaml', 'logs', 'metrics.json']
