"""The orchestrator's watchdogs on a scripted graph view (no processes): stall, heartbeat,
rogue publishers, /clock jumps; and the run-outcome verdicts (exit 4)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from wave_bringup import stop
from wave_bringup.config import load_config
from wave_bringup.experiment import outcome_fault, verdict_line
from wave_bringup.graph import expected_publishers, node_specs
from wave_bringup.monitor import GraphMonitor
from wave_bringup.orchestrator import (
    UNKNOWN_NODE,
    UNNAMED_GRACE_S,
    Orchestrator,
    OrchestratorError,
    RunInterrupted,
    check_run_id,
    ros_env,
)


@dataclass
class FakeMonitor:
    """What _check_graph reads from a GraphMonitor."""

    clock_fault: str | None = None
    status_seen: dict[str, tuple[float, float]] = field(default_factory=dict)
    rogue: list[str] = field(default_factory=list)

    def rogue_publishers(
        self, expected: dict[str, set[str]], allow: set[str], own_pids: set[int]
    ) -> list[str]:
        assert '/stewart/leg_command' in expected
        return self.rogue


def make_orch(tmp_path: Path, **run: Any) -> Orchestrator:
    cfg = load_config(None, {'run': {'warmup_s': 1.0, 'duration_s': 30.0, **run}})
    orch = Orchestrator(cfg, tmp_path, run_id='checks', progress=False)
    orch._init_checks(0.0, node_specs(cfg, tmp_path / 'checks', 'checks'))
    return orch


def test_sim_time_that_stops_advancing_is_a_stall(tmp_path: Path) -> None:
    orch = make_orch(tmp_path, stall_timeout_s=1.0, heartbeat_timeout_s=3600.0)
    mon = FakeMonitor()
    try:
        orch._check_graph(mon, 5.0)  # progress
        orch._progress = (time.monotonic() - 2.0, 5.0)  # 2 s of wall time ago, bound 1 s
        with pytest.raises(OrchestratorError, match=r'stalled: sim time has not advanced from 5'):
            orch._check_graph(mon, 5.0)
        assert orch.fault is not None and orch.fault.startswith('stalled')
    finally:
        orch.close()


def test_progress_resets_the_stall_watchdog(tmp_path: Path) -> None:
    orch = make_orch(tmp_path, stall_timeout_s=1.0, heartbeat_timeout_s=3600.0)
    mon = FakeMonitor()
    try:
        orch._progress = (time.monotonic() - 2.0, 5.0)
        orch._check_graph(mon, 5.02)  # advanced: no fault, watchdog restarted
        assert orch._progress[1] == pytest.approx(5.02) and orch.fault is None
    finally:
        orch.close()


def test_a_silent_node_is_named_only_if_sim_time_went_on_without_it(tmp_path: Path) -> None:
    orch = make_orch(tmp_path, stall_timeout_s=3600.0, heartbeat_timeout_s=1.0)
    now = time.monotonic()
    names = {s.node_name for s in orch._specs}
    mon = FakeMonitor(status_seen={n: (now, 10.0) for n in names})
    try:
        mon.status_seen['wave_predictor'] = (now - 5.0, 10.0)  # silent for 5 s of wall time …
        orch._check_graph(mon, 11.0)  # … but sim time moved 1 s only (< 3 periods): no fault
        assert orch.fault is None
        orch._next_check = 0.0
        with pytest.raises(OrchestratorError, match=r'node predictor does not answer'):
            orch._check_graph(mon, 14.0)  # 4 s of sim without its /diagnostics
    finally:
        orch.close()


def test_rogue_publishers_and_clock_jumps_end_the_run_naming_them(tmp_path: Path) -> None:
    orch = make_orch(tmp_path)
    try:
        with pytest.raises(OrchestratorError, match=r"rogue publisher: /clock is also published"):
            orch._check_graph(FakeMonitor(rogue=["/clock is also published by node 'x'"]), 1.0)
        orch._next_check = 0.0
        with pytest.raises(OrchestratorError, match=r'/clock jumped'):
            orch._check_graph(FakeMonitor(clock_fault='/clock jumped from 1 s to 1001 s'), 1.0)
    finally:
        orch.close()


def test_an_unnamed_publisher_gets_a_grace_per_episode(tmp_path: Path) -> None:
    """An endpoint seen before (or, at a killed node's lease expiry, after) its node's name is not
    a rogue for UNNAMED_GRACE_S; a second episode later in the run gets its own grace (the CI
    failure of a restart test: the grace of the restart's episode had been spent at start-up), and
    an unnamed publisher that stays unnamed past the grace is a rogue."""
    orch = make_orch(tmp_path)
    unnamed = FakeMonitor(rogue=[f"/diagnostics is also published by node '{UNKNOWN_NODE}'"])
    try:
        orch._check_graph(unnamed, 1.0)  # episode 1 starts
        orch._next_check = 0.0
        orch._check_graph(FakeMonitor(), 1.1)  # named: the episode is over
        assert orch._unnamed_since is None, 'the grace was not reset'
        orch._next_check = 0.0
        orch._check_graph(unnamed, 1.2)  # episode 2: its own grace, not episode 1's
        assert orch.fault is None
        orch._unnamed_since -= UNNAMED_GRACE_S + 0.1  # episode 2 has lasted past the grace
        orch._next_check = 0.0
        with pytest.raises(OrchestratorError, match=r'rogue publisher: /diagnostics .*UNKNOWN'):
            orch._check_graph(unnamed, 1.3)
    finally:
        orch.close()


def test_a_named_rogue_gets_no_grace_even_beside_an_unnamed_one(tmp_path: Path) -> None:
    orch = make_orch(tmp_path)
    both = FakeMonitor(
        rogue=[
            f"/diagnostics is also published by node '{UNKNOWN_NODE}'",
            "/clock is also published by node 'x'",
        ]
    )
    try:
        with pytest.raises(OrchestratorError, match=r'rogue publisher: /diagnostics'):
            orch._check_graph(both, 1.0)
    finally:
        orch.close()


def test_check_publishers_false_turns_the_publisher_check_off(tmp_path: Path) -> None:
    orch = make_orch(tmp_path, check_publishers=False)
    try:
        orch._check_graph(FakeMonitor(rogue=['anything']), 1.0)
        assert orch.fault is None
    finally:
        orch.close()


def test_a_stop_request_interrupts_with_the_signal(tmp_path: Path) -> None:
    orch = make_orch(tmp_path)
    try:
        stop.request(15)
        with pytest.raises(RunInterrupted) as info:
            orch._check_stop()
        assert info.value.signum == 15 and str(info.value) == 'interrupted by SIGTERM'
        assert stop.exit_code(info.value.signum) == 143
    finally:
        stop.reset()
        orch.close()


def test_monitor_clock_jump_detection(tmp_path: Path) -> None:
    """GraphMonitor._on_clock: steady ticks pass, a step > 1 s or back is a fault, time holds."""
    mon = GraphMonitor.__new__(GraphMonitor)  # the callback only, no ROS node
    mon.sim_time_s, mon.clock_fault, mon.clock_jump_s, mon._last_clock_s = 0.0, None, 1.0, None
    mon._last_clock_wall = None

    def clock(t: float) -> SimpleNamespace:
        return SimpleNamespace(clock=SimpleNamespace(sec=int(t), nanosec=round((t % 1) * 1e9)))

    for k in range(100):
        mon._on_clock(clock(0.02 * k))
    assert mon.clock_fault is None and mon.sim_time_s == pytest.approx(1.98)
    mon._on_clock(clock(1001.98))
    assert mon.clock_fault is not None and 'jumped from 1.980 s to 1001.980 s' in mon.clock_fault
    assert mon.sim_time_s == pytest.approx(1.98)
    back = GraphMonitor.__new__(GraphMonitor)
    back.sim_time_s, back.clock_fault, back.clock_jump_s, back._last_clock_s = 0.0, None, 1.0, None
    back._last_clock_wall = None
    back._on_clock(clock(5.0))
    back._on_clock(clock(4.98))
    assert back.clock_fault is not None


def test_a_clock_step_after_a_starved_monitor_is_not_a_jump(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The monitor takes /clock best-effort (keep-last 5): starved of CPU for 1.5 s of wall time
    (an overloaded machine) it sees 18.00 s then 19.42 s, a step a simulator can make in
    that time (CI saw this as a false clock jump); 1000 s after 1.5 s is still one."""
    from wave_bringup import monitor as monitor_mod

    wall = [100.0]
    monkeypatch.setattr(monitor_mod.time, 'monotonic', lambda: wall[0])

    def clock(t: float) -> SimpleNamespace:
        return SimpleNamespace(clock=SimpleNamespace(sec=int(t), nanosec=round((t % 1) * 1e9)))

    def fresh() -> GraphMonitor:
        mon = GraphMonitor.__new__(GraphMonitor)
        mon.sim_time_s, mon.clock_fault, mon.clock_jump_s = 0.0, None, 1.0
        mon._last_clock_s = mon._last_clock_wall = None
        mon._on_clock(clock(18.0))
        wall[0] += 1.5  # the monitor did not run for 1.5 s
        return mon

    mon = fresh()
    mon._on_clock(clock(19.42))
    assert mon.clock_fault is None and mon.sim_time_s == pytest.approx(19.42)
    mon = fresh()
    mon._on_clock(clock(1018.0))
    assert mon.clock_fault is not None and 'jumped from 18.000 s to 1018.000 s' in mon.clock_fault


def test_every_topic_with_a_single_producer_is_guarded(tmp_path: Path) -> None:
    """expected_publishers covers each data topic a node of the run publishes."""
    cfg = load_config(None, {'run': {'warmup_s': 1.0, 'duration_s': 30.0}})
    guarded = expected_publishers(cfg)
    for topic in (
        '/clock',
        '/deck/pose_measured',
        '/deck/pose_filtered',
        '/deck/pose_predicted',
        '/stewart/leg_command',
        '/stewart/joint_states',
        '/platform/pose',
        '/wave/elevation',
        '/deck/filter_delay',
    ):
        assert len(guarded[topic]) == 1, topic
    names = {s.node_name for s in node_specs(cfg, tmp_path, 'x')}
    assert set().union(*guarded.values()) <= names


@pytest.mark.parametrize(
    ('bad', 'ok'), [('../x', 'x'), ('/abs', 'abs'), ('a/b', 'a_b'), ('..', 'r..1'), ('', 'r')]
)
def test_run_id_is_one_path_component(bad: str, ok: str) -> None:
    with pytest.raises(OrchestratorError, match='--run-id'):
        check_run_id(bad)
    assert check_run_id(ok) == ok


def test_ros_env_sets_rmw_and_discovery_whatever_the_shell_says(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_cyclonedds_cpp')
    env = ros_env(7)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp' and env['ROS_DOMAIN_ID'] == '7'
    assert ros_env(7, 'SUBNET')['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'


def test_the_dds_environment_that_shapes_a_run_is_recorded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """metrics.json's discovery record names the Fast DDS profile file (and the like) a run was
    started under; none when unset."""
    from wave_bringup.orchestrator import DDS_ENV, discovery_record

    cfg = load_config(None, {'run': {'warmup_s': 1.0, 'duration_s': 30.0}})
    for key in DDS_ENV:
        monkeypatch.delenv(key, raising=False)
    assert 'environment' not in discovery_record(cfg, {})
    monkeypatch.setenv('FASTDDS_DEFAULT_PROFILES_FILE', '/etc/dds/shm_off.xml')
    rec = discovery_record(cfg, {'ROS_DISCOVERY_SERVER': '127.0.0.1:11811'})
    assert rec['environment'] == {
        'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/dds/shm_off.xml',
        'ROS_DISCOVERY_SERVER': '127.0.0.1:11811',
    }


def test_outcome_verdicts() -> None:
    """Exit-4 causes: commands out of limits at the simulator, deadline misses over the bound, a
    predictor that faulted (its node's last /diagnostics)."""
    cfg = load_config(None, {'run': {'warmup_s': 1.0, 'duration_s': 30.0}})
    assert outcome_fault(cfg, {'ticks': 1000, 'deadline_misses': 50}) is None  # = 5 %, bound 5 %
    miss = outcome_fault(cfg, {'ticks': 1000, 'deadline_misses': 51})
    assert miss is not None and 'exceed run.max_miss_fraction 0.05' in miss
    bad = outcome_fault(cfg, {'ticks': 1000, 'commands_out_of_limits': 3})
    assert bad is not None and bad.startswith('3 leg commands out of limits')
    ok = {'ticks': 1000}
    assert outcome_fault(cfg, ok, {'predictor_faults': 0}) is None
    pf = outcome_fault(
        cfg, ok, {'predictor_faults': 2, 'predictor_fault_first': 'x.predict: ValueError: bug'}
    )
    assert pf is not None and pf.startswith('the predictor faulted 2 times (first: x.predict:')
    line = verdict_line({'run_id': 'r', 'exit_code': 4, 'fault': bad})
    assert line == f'wavecomp: run r FAILED (exit 4): {bad}'
    assert verdict_line({'run_id': 'r', 'exit_code': 0}) == 'wavecomp: run r OK'


def test_a_node_that_died_of_a_full_disk_is_said_to_have() -> None:
    """The recorder's last line on ENOSPC (see test_bad_inputs) becomes part of the run's fault."""
    from wave_bringup.orchestrator import _death_cause

    tail = '[recorder] cannot write the bag x.mcap: no space left on device (ENOSPC); recording …'
    assert _death_cause(tail) == ': no space left on device (ENOSPC)'
    assert _death_cause('[recorder] closed bag x.mcap') == ''


def test_a_signal_ignored_at_start_stays_ignored() -> None:
    """nohup (SIGHUP ignored) and background jobs of scripts (SIGINT ignored) keep their runs."""
    import signal

    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with stop.stop_on_signals():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            assert callable(signal.getsignal(signal.SIGTERM))  # the others are the stop
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, before)


def test_params_files_keep_strings_strings(tmp_path: Path) -> None:
    """A run id 'y' or '1e3' must reach the recorder as a string: rcl's YAML would read a plain
    y as a bool and 1e3 as a double. Parameter names stay plain."""
    import yaml

    from wave_bringup.graph import NodeSpec
    from wave_bringup.orchestrator import _params_file

    spec = NodeSpec('recorder', 'recorder', 'm', 'main', {'bag_name': 'y', 'x.mode': 'lockstep'})
    for value in ('y', 'n', 'on', '1e3', 'nan', '/tmp/a b'):
        spec = NodeSpec(
            'recorder', 'recorder', 'm', 'main', {'bag_name': value, 'mode': 'lockstep'}
        )
        _params_file(tmp_path / 'p.yaml', 'recorder', spec)
        text = (tmp_path / 'p.yaml').read_text()
        assert f"bag_name: '{value}'" in text, text
        assert 'mode: lockstep' in text and 'ros__parameters:' in text
        assert yaml.safe_load(text)['recorder']['ros__parameters']['bag_name'] == value


def test_a_launch_prefix_that_is_no_command_is_refused() -> None:
    from wave_bringup.orchestrator import check_launch_prefix

    with pytest.raises(OrchestratorError, match=r"'/nonexistent/cmd' is not an executable command"):
        check_launch_prefix({'wave_sim': ['/nonexistent/cmd', '-x']})
    assert check_launch_prefix({'wave_sim': ['nice', '-n', '5']}) == {
        'wave_sim': ['nice', '-n', '5']
    }


def test_a_run_directory_made_by_another_run_meanwhile_is_not_written(tmp_path: Path) -> None:
    """Two runs racing for one id: the loser is refused (exit 2) and writes nothing there."""
    from wave_bringup.orchestrator import RunRefused

    orch = make_orch(tmp_path)
    try:
        (tmp_path / 'checks').mkdir()  # the other run got there first
        (tmp_path / 'checks' / 'metrics.json').write_text('{"winner": true}')
        with pytest.raises(RunRefused, match='appeared before the run started'):
            orch.prepare()
        assert not orch.owns_run_dir
        assert (tmp_path / 'checks' / 'metrics.json').read_text() == '{"winner": true}'
    finally:
        orch.close()


def test_a_dead_live_view_fails_the_start_but_not_a_running_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The live view is only a viewer (issue 19): if it dies before tick 0 (a busy port) the run
    does not start; if it dies during the run, the run goes on without it, said on stderr, and
    its heartbeat no longer expected (its publishers stay allowed: a killed process's endpoints
    stay in the DDS graph until its lease expires). One that is stopped or silent is killed."""
    import os
    import subprocess
    import sys

    from wave_bringup.graph import LIVE_ROLE, LiveView
    from wave_bringup.orchestrator import NodeProcess

    cfg = load_config(None, {'run': {'warmup_s': 1.0, 'duration_s': 30.0}})
    live = LiveView(port=0)
    assert LIVE_ROLE in expected_publishers(cfg, live=True)['/diagnostics']
    assert LIVE_ROLE not in expected_publishers(cfg)['/diagnostics']

    def dead_live(orch: Orchestrator) -> None:
        spec = next(s for s in orch._specs if s.role == LIVE_ROLE)
        log = tmp_path / f'{orch.run_id}_live.log'
        log.write_text('configuration error: port: cannot listen on 127.0.0.1:8765 (busy)\n')
        proc = subprocess.Popen([sys.executable, '-c', 'raise SystemExit(2)'])
        proc.wait()
        orch.procs[LIVE_ROLE] = NodeProcess(spec, proc, log, open(log, 'ab'))

    for run_id, sim_time in (('before', None), ('during', 12.5)):
        orch = Orchestrator(cfg, tmp_path, run_id=run_id, progress=False, live=live)
        specs = node_specs(cfg, tmp_path / run_id, run_id, live=live)
        assert [s.role for s in specs][:2] == ['recorder', LIVE_ROLE]
        orch._init_checks(0.0, specs)
        dead_live(orch)
        if sim_time is None:
            with pytest.raises(OrchestratorError, match='node live_view died with exit code 2'):
                orch._check_alive(sim_time)
            continue
        orch._check_alive(sim_time)
        assert LIVE_ROLE not in orch.procs
        assert orch.result['live_view_died'] == {'exit_code': 2, 'sim_time_s': 12.5}
        err = capsys.readouterr().err
        assert 'the live view died with exit code 2 at t=12.50 s' in err
        assert 'the run goes on without it' in err
        assert orch.gone_exit_codes == {LIVE_ROLE: 2}
        # the other nodes' heartbeats are all fresh: the dead viewer's silence is not a fault
        now = time.monotonic()
        seen = {s.node_name: (now, 100.0) for s in specs if s.role != LIVE_ROLE}
        orch._check_graph(FakeMonitor(status_seen=seen), 100.0)

    # a live view that is stopped (SIGSTOP) or silent is killed, and the run goes on
    import signal

    for run_id, how in (('stopped', 'stop'), ('silent', 'silent')):
        orch = Orchestrator(cfg, tmp_path, run_id=run_id, progress=False, live=live)
        specs = node_specs(cfg, tmp_path / run_id, run_id, live=live)
        orch._init_checks(0.0, specs)
        spec = next(s for s in specs if s.role == LIVE_ROLE)
        proc = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
        log = tmp_path / f'{run_id}_live.log'
        orch.procs[LIVE_ROLE] = NodeProcess(spec, proc, log, open(log, 'ab'))
        now = time.monotonic()
        seen = {s.node_name: (now, 100.0) for s in specs}
        if how == 'stop':
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(0.1)
            orch._stopped_since[LIVE_ROLE] = now - 2.0
        else:
            seen[LIVE_ROLE] = (now - 2.0 * cfg.run.heartbeat_timeout_s, 10.0)
        orch._check_graph(FakeMonitor(status_seen=seen), 100.0)
        assert LIVE_ROLE not in orch.procs and proc.poll() == -signal.SIGKILL
        err = capsys.readouterr().err
        assert 'the run goes on without it' in err and 'killed' in err, err
        assert orch.result['live_view_died']['exit_code'] == -signal.SIGKILL
