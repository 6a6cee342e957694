"""Fault injection against the real multi-process graph (issue 9; see docs/faults.md).

Every graph test runs ``run_experiment`` (one OS process per node, lockstep) with a ``faults``
section and asserts on the recorded bag: no leg command outside the stroke/speed/acceleration
limits, no sim-topic message lost, the fault counted where a node can see it, and the filter
back to its no-fault accuracy after the fault. Process faults SIGKILL one node at a seeded sim
time and check the orchestrator's detection (≤ 1 s), the one-line cause and the bag.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from wave_bringup.bag.reader import needs_recovery, recover
from wave_bringup.config import build_config, load_config
from wave_bringup.experiment import run_experiment
from wave_bringup.report import leg_metrics
from wave_bringup.series import find_bag, load_series
from wave_sim.faults import FaultConfig, FaultError, SensorFaults, fault_times
from wavecomp_common.config import ConfigError

#: every sensor/transport fault run: 12 s of sim, fault at 3 s, seed 3
DURATION_S = 12.0
SEED = 3
RATE_HZ = 50.0
TICKS = int(round(DURATION_S * RATE_HZ)) + 1
SIM_TOPICS = ('/deck/pose_true', '/platform/pose', '/stewart/joint_states', '/wave/elevation')
LOG_TOPICS = {'/rosout', '/parameter_events'}


# ---- helpers ------------------------------------------------------------------------------
def _cfg(
    faults: dict[str, Any],
    run: dict[str, Any] | None = None,
    controller: dict[str, Any] | None = None,
) -> Any:
    # max_miss_fraction 1: these faults cost deadline misses by design (a restart gap, dropped
    # outputs); each test asserts its own miss count, the run's failure bound is not the subject
    r = {
        'duration_s': DURATION_S,
        'warmup_s': 2.0,
        'seed': SEED,
        'report': False,
        'max_miss_fraction': 1.0,
    }
    r.update(run or {})
    return load_config(overrides={'run': r, 'faults': faults, 'controller': controller or {}})


def _counts(bag_dir: Path) -> dict[str, int]:
    with AnyReader([bag_dir]) as r:
        return {c.topic: c.msgcount for c in r.connections if c.topic not in LOG_TOPICS}


def _last_diag(run_dir: Path) -> dict[str, dict[str, str]]:
    """Last /diagnostics status of every node in the bag: {'/hinf_filter': {key: value}}."""
    from mcap_ros2.reader import read_ros2_messages

    out: dict[str, dict[str, str]] = {}
    for m in read_ros2_messages(str(find_bag(run_dir)), topics=['/diagnostics']):
        for st in m.ros_msg.status:
            out[st.name] = {'message': st.message, **{kv.key: kv.value for kv in st.values}}
    return out


def _rolling_filter_error(
    s: dict[str, np.ndarray], window_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(t, rolling RMS of filtered − true heave [m]) over ``window_s``, on the filter's stamps."""
    e = s['filt'][:, 2] - np.interp(s['filt_t'], s['true_t'], s['true'][:, 2])
    n = max(1, int(round(window_s * RATE_HZ)))
    rms = np.sqrt(np.convolve(e**2, np.ones(n) / n, mode='full')[: len(e)])
    return s['filt_t'], rms


def _recovery_time(run_dir: Path, base_dir: Path, fault_end_s: float) -> float:
    """Sim time [s] after ``fault_end_s`` from which the filter's rolling heave error stays within
    1.5 × the no-fault run's + 1 cm (inf if it never does before the end)."""
    t, f = _rolling_filter_error(load_series(run_dir, use_cache=False))
    tb, b = _rolling_filter_error(load_series(base_dir))
    ref = np.interp(t, tb, b)
    bad = (t >= fault_end_s) & (f > 1.5 * ref + 0.01)
    if not bad.any():
        return 0.0
    last = float(t[bad][-1])
    return math.inf if last >= t[-1] - 1.0 else last - fault_end_s + 1.0 / RATE_HZ


def _check_common(m: dict[str, Any], run_dir: Path, measured_extra: int = 0) -> dict[str, int]:
    """Run finished, 0 commands out of limits, every sim topic complete in the bag."""
    assert m['exit_code'] == 0, m.get('error')
    assert all(code == 0 for code in m['exit_codes'].values()), m['exit_codes']
    assert m['legs']['commands_out_of_limits'] == 0, m['legs']
    assert m['sim_stats']['ticks'] == TICKS
    counts = _counts(run_dir)
    for topic in SIM_TOPICS:
        assert counts[topic] == TICKS, (topic, counts[topic])  # messages lost from the bag: 0
    dropped = int(m['sim_stats'].get('sensor_dropout_ticks', 0))
    assert counts['/deck/pose_measured'] == TICKS - dropped + measured_extra
    return counts


@pytest.fixture(scope='module')
def baseline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The no-fault run of the same seed (lockstep: identical to every fault run until its fault)."""
    out = tmp_path_factory.mktemp('faults')
    m = run_experiment(_cfg({}), out, run_id='baseline', progress=False, quiet=True)
    _check_common(m, out / 'baseline')
    assert m['deadline_misses'] == 0
    assert _counts(out / 'baseline')['/stewart/leg_command'] == TICKS
    return out / 'baseline'


def _record(name: str, **row: Any) -> None:
    """Append a row of the fault table (docs/faults.md) to $FAULT_TABLE, if set."""
    import os

    path = os.environ.get('FAULT_TABLE')
    if path:
        with open(path, 'a') as f:
            f.write(json.dumps({'fault': name, **row}) + '\n')


# ---- pure: config and the sensor-fault transform -------------------------------------------
def test_default_faults_are_off_and_identity() -> None:
    cfg = FaultConfig()
    assert not cfg.sensor_active and not cfg.transport_active and cfg.kill_role == ''
    sf = SensorFaults(cfg, 0.02, [0.005, 0.001, 0.001], 1)
    y = np.array([0.1, 0.02, -0.03])
    for k in range(1000):
        out = sf.apply(k, y)
        assert len(out) == 1 and out[0][0] == k and np.array_equal(out[0][1], y)


def test_sensor_faults_transform_as_documented() -> None:
    dt = 0.02
    cfg = FaultConfig(
        nonfinite_at_s=1.0,
        nonfinite_duration_s=0.1,
        nonfinite_kind='mixed',
        frozen_at_s=2.0,
        frozen_duration_s=0.2,
        spike_at_s=3.0,
        spike_window_s=0.5,
        spike_count=4,
        spike_sigma=10.0,
        dropout_at_s=4.0,
        dropout_duration_s=0.5,
        stamp_fault_at_s=5.0,
        stamp_fault_count=4,
        stamp_fault_kind='both',
        stamp_fault_lag_ticks=3,
        bias_at_s=6.0,
        bias_heave_m=0.2,
        bias_angle_deg=1.0,
    )
    sigma = np.array([0.005, 0.001, 0.002])
    sf = SensorFaults(cfg, dt, sigma, 7)
    outs = {k: sf.apply(k, np.array([k * 1e-3, 0.0, 0.0])) for k in range(400)}
    assert all(not np.all(np.isfinite(outs[k][0][1])) for k in range(50, 55))
    assert {bool(np.isnan(outs[k][0][1][0])) for k in range(50, 55)} == {
        True,
        False,
    }  # NaN and -Inf
    assert all(np.array_equal(outs[k][0][1], outs[100][0][1]) for k in range(100, 110))  # frozen
    assert not np.array_equal(outs[110][0][1], outs[100][0][1])
    spiked = [k for k in range(150, 175) if not np.allclose(outs[k][0][1], [k * 1e-3, 0, 0])]
    assert len(spiked) == 4
    for k in spiked:
        assert np.allclose(np.abs(outs[k][0][1] - [k * 1e-3, 0, 0]), 10.0 * sigma)
    assert [k for k in range(400) if not outs[k]] == list(range(200, 225))  # dropout
    extra = [(k, outs[k][1][0]) for k in range(400) if len(outs[k]) == 2]
    assert extra == [(250, 250), (251, 248), (252, 252), (253, 250)]
    assert np.allclose(outs[300][0][1], [0.3 + 0.2, math.radians(1.0), math.radians(1.0)])
    assert np.allclose(outs[299][0][1], [0.299, 0.0, 0.0])
    assert sf.counts == {
        'nonfinite': 5,
        'frozen': 10,
        'spikes': 4,
        'dropout': 25,
        'duplicate': 2,
        'out_of_order': 2,
        'biased': 100,
    }


def test_fault_times_are_seeded() -> None:
    cfg = FaultConfig(jitter_s=2.0, kill_role='predictor', kill_at_s=3.0)
    a, b, c = fault_times(cfg, 5), fault_times(cfg, 5), fault_times(cfg, 6)
    assert a == b and a != c
    assert all(0.0 <= t - base <= 2.0 for t, base in zip(a, (5.0,) * 7 + (3.0,)))


@pytest.mark.parametrize(
    ('data', 'words'),
    [
        ({'faults': {'dropout_duration_s': -1.0}}, ['faults.dropout_duration_s', 'allowed']),
        ({'faults': {'drop_probability': 1.5}}, ['faults.drop_probability', '[0.0, 1.0]']),
        ({'faults': {'kill_role': 'orchestrator'}}, ['faults.kill_role', "'orchestrator'"]),
        ({'faults': {'spike_count': 2.5}}, ['faults.spike_count', 'integer']),
        ({'faults': {'nonfinite_kind': 'nan'}}, ['faults.nonfinite_kind', 'nan_values']),
        ({'faults': {'dropout_s': 1.0}}, ["'faults.dropout_s'", 'dropout_duration_s']),
        ({'faults': {'delay_s': 'slow'}}, ['faults.delay_s', 'number']),
    ],
)
def test_bad_fault_config_is_refused_before_start(data: dict, words: list[str]) -> None:
    with pytest.raises(ConfigError) as err:
        build_config(data)
    for w in words:
        assert w in str(err.value), (w, str(err.value))
    with pytest.raises(FaultError):
        FaultConfig(dropout_duration_s=-1.0)


# ---- sensor faults: real graph runs --------------------------------------------------------
NEUTRAL_AFTER_S = 0.5
SENSOR_FAULTS = {
    # name: (faults section, fault end [s], extra measured messages)
    'nan_inf_burst': (
        {'nonfinite_at_s': 3.0, 'nonfinite_duration_s': 0.3, 'nonfinite_kind': 'mixed'},
        3.3,
        0,
    ),
    'frozen_3s': ({'frozen_at_s': 3.0, 'frozen_duration_s': 3.0}, 6.0, 0),
    'spikes_10sigma': ({'spike_at_s': 3.0, 'spike_window_s': 1.0, 'spike_count': 5}, 4.0, 0),
    'dropout_0.1s': (
        {'dropout_at_s': 3.0, 'dropout_duration_s': 0.1},
        3.1,
        0,
    ),  # the range: 0.1-5 s
    'dropout_1.5s': ({'dropout_at_s': 3.0, 'dropout_duration_s': 1.5}, 4.5, 0),
    'dropout_5s': ({'dropout_at_s': 3.0, 'dropout_duration_s': 5.0}, 8.0, 0),
    'dup_out_of_order_stamps': ({'stamp_fault_at_s': 3.0, 'stamp_fault_count': 10}, 3.2, 10),
    'step_bias': ({'bias_at_s': 3.0, 'bias_heave_m': 0.1, 'bias_angle_deg': 0.5}, 3.0, 0),
}


@pytest.mark.multiprocess
@pytest.mark.parametrize('name', list(SENSOR_FAULTS))
def test_sensor_fault_run_completes_within_limits_and_recovers(name: str, baseline: Path) -> None:
    faults, end_s, extra = SENSOR_FAULTS[name]
    out = baseline.parent
    # neutral return after 0.5 s of lost input (default 2 s) so the 1.5 s dropout exercises it; the
    # setting only acts on input loss, so the run equals the baseline until the fault
    m = run_experiment(
        _cfg(faults, controller={'neutral_return_after_s': NEUTRAL_AFTER_S}),
        out,
        run_id=name,
        progress=False,
        quiet=True,
    )
    run_dir = out / name
    counts = _check_common(m, run_dir, measured_extra=extra)
    st = m['sim_stats']
    diag = _last_diag(run_dir)
    filt, pred, ctrl = diag['/hinf_filter'], diag['/wave_predictor'], diag['/stewart_controller']
    rej = {
        k: int(v) for k, v in filt.items() if k.startswith('rejected_') and k != 'rejected_total'
    }
    recovery = math.nan
    if name == 'nan_inf_burst':
        assert st['fault_nonfinite'] == 15
        assert rej.get('rejected_nan', 0) + rej.get('rejected_inf', 0) == 15
        assert (
            int(filt['invalid_outputs']) == 15
        )  # each rejected tick answered with an all-NaN sample
        assert (
            int(pred['coasted_outputs']) == 15 and int(pred['empty_paths']) == 0
        )  # < coast_limit_s: coasted
        assert m['deadline_misses'] == 0 and counts['/stewart/leg_command'] == TICKS
    elif name == 'dup_out_of_order_stamps':
        assert st['fault_duplicate'] == 5 and st['fault_out_of_order'] == 5
        assert rej == {'rejected_duplicate': 5, 'rejected_out_of_order': 5}
        assert m['deadline_misses'] == 0 and counts['/stewart/leg_command'] == TICKS
        assert (
            int(pred['rejected_total']) == 0 and int(ctrl['rejections']) == 0
        )  # stopped at the filter
    elif name.startswith('dropout'):
        n = int(round(faults['dropout_duration_s'] * RATE_HZ))
        assert st['sensor_dropout_ticks'] == n and st['fault_dropout'] == n
        long_gap = (
            faults['dropout_duration_s'] > 0.5
        )  # > gap_reset_s: re-initialised, said on /diagnostics
        # the sim does not wait on a dropped tick; at the end of a long dropout one tick has been seen
        # to go unanswered once (wall-timing race between the controller's stale timer and the
        # first new Path; see docs/faults.md): that tick is a counted deadline miss, the command held
        assert m['deadline_misses'] <= (1 if long_gap else 0)
        assert int(filt['gap_resets']) == int(long_gap) and int(pred['gap_resets']) == int(long_gap)
        if long_gap:
            # the controller held, then returned to neutral at limited speed, and the sim applied it
            assert int(ctrl['controller_holds']) > 0 and int(ctrl['controller_neutral_returns']) > 0
            assert st['dropout_commands_applied'] > 0
            _check_neutral_return_speed(run_dir, m, faults['dropout_at_s'], end_s)
    elif name == 'frozen_3s':
        # detected after frozen_after_s (0.2 s = 10 ticks from the window's first sample), rejected
        # to the end of the freeze; the predictor coasts coast_limit_s (1 s = 50 ticks) after the last
        # accepted sample, then says 'no forecast'; the controller holds, then returns to neutral
        cfg = load_config()
        n_acc = int(round(cfg.filter.frozen_after_s * RATE_HZ))
        n_coast = int(round(cfg.predictor.coast_limit_s * RATE_HZ))
        assert st['fault_frozen'] == 150
        assert rej == {'rejected_frozen': 150 - n_acc}, rej
        assert int(filt['frozen_episodes']) == 1 and filt['sensor_frozen'] == 'False'
        assert (
            int(filt['gap_resets']) == 1 and int(pred['gap_resets']) == 1
        )  # re-initialised from fresh data
        assert (
            int(pred['coasted_outputs']) == n_coast
            and int(pred['empty_paths']) == 150 - n_acc - n_coast
        )
        assert int(ctrl['controller_holds']) > 0 and int(ctrl['controller_neutral_returns']) > 0
        assert m['deadline_misses'] == 0 and counts['/stewart/leg_command'] == TICKS
        _check_neutral_return_speed(
            run_dir,
            m,
            faults['frozen_at_s'] + cfg.filter.frozen_after_s + cfg.predictor.coast_limit_s,
            end_s,
        )
    elif name == 'spikes_10sigma':
        assert st['fault_spikes'] == 5
    elif name == 'step_bias':
        assert st['fault_biased'] == TICKS - int(3.0 * RATE_HZ)
    if name != 'step_bias':  # a step bias is indistinguishable from motion: nothing to recover
        recovery = _recovery_time(run_dir, baseline, end_s)
        assert recovery < DURATION_S - end_s - 1.0, f'filter not recovered after {name}'
    _record(
        name,
        outcome='completed, exit 0',
        out_of_limits=m['legs']['commands_out_of_limits'],
        lost=0,
        recovery_s=recovery,
        deadline_misses=m['deadline_misses'],
        filter_rejected=sum(rej.values()),
        gap_resets=int(filt['gap_resets']),
    )


def _check_neutral_return_speed(
    run_dir: Path, m: dict[str, Any], start_s: float, end_s: float
) -> None:
    """Commands issued while the input was lost move every leg at ≤ the neutral-return speed."""
    cfg = load_config(overrides={'run': {'duration_s': DURATION_S, 'warmup_s': 2.0}})
    s = load_series(run_dir)
    keep = (s['cmd_t'] > start_s + cfg.controller.stale_timeout_s + NEUTRAL_AFTER_S) & (
        s['cmd_t'] < end_s
    )
    assert keep.sum() > 5
    t, pos = s['cmd_t'][keep], s['cmd_pos'][keep]
    v = np.abs(np.diff(pos, axis=0)) / np.diff(t)[:, None]
    assert float(v.max()) <= cfg.controller.neutral_return_speed_mps * (1 + 1e-6)


# ---- transport faults ----------------------------------------------------------------------
@pytest.mark.multiprocess
def test_dropped_filter_outputs_are_deadline_misses_with_the_command_held(baseline: Path) -> None:
    """/deck/pose_filtered loses 5 % of its messages for 5 s: each lost tick is one deadline miss."""
    faults = {'transport_at_s': 3.0, 'transport_duration_s': 5.0, 'drop_probability': 0.05}
    out = baseline.parent
    m = run_experiment(
        _cfg(faults, {'deadline_timeout_s': 0.1}),
        out,
        run_id='drop_filtered',
        progress=False,
        quiet=True,
    )
    run_dir = out / 'drop_filtered'
    counts = _check_common(m, run_dir)
    filt = _last_diag(run_dir)['/hinf_filter']
    dropped = int(filt['fault_dropped_outputs'])
    assert dropped > 0
    # the chain cannot answer a dropped tick: one deadline miss each, inside the window (with a
    # 0.1 s timeout the first few ticks after start also miss: the nodes' first calls are slow)
    import re

    log = (run_dir / 'logs' / 'wave_sim.log').read_text()
    miss_t = [float(x) for x in re.findall(r'deadline miss #\d+ at t=([0-9.]+) s', log)]
    assert len([t for t in miss_t if 3.0 <= t < 8.0]) == dropped
    assert counts['/deck/pose_filtered'] == TICKS - dropped
    assert (
        counts['/stewart/leg_command']
        == counts['/deck/pose_predicted']
        >= TICKS - m['deadline_misses']
    )
    recovery = _recovery_time(run_dir, baseline, 8.0)
    _record(
        'drop 5% /deck/pose_filtered',
        outcome='completed, exit 0',
        out_of_limits=0,
        lost=0,
        recovery_s=recovery,
        deadline_misses=m['deadline_misses'],
        filter_rejected=0,
        gap_resets=0,
    )


@pytest.mark.multiprocess
def test_slow_filter_callback_misses_deadlines_and_the_run_goes_on(baseline: Path) -> None:
    """The filter sleeps 0.15 s per callback for 0.2 s of sim (deadline 0.1 s): misses, then normal."""
    faults = {'transport_at_s': 3.0, 'transport_duration_s': 0.2, 'delay_s': 0.15}
    out = baseline.parent
    m = run_experiment(
        _cfg(faults, {'deadline_timeout_s': 0.1}),
        out,
        run_id='slow_filter',
        progress=False,
        quiet=True,
    )
    run_dir = out / 'slow_filter'
    _check_common(m, run_dir)
    assert m['deadline_misses'] > 0
    assert int(_last_diag(run_dir)['/hinf_filter']['fault_delayed_callbacks']) == 10
    assert m['sim_stats'].get('rejected_stale_stamp', 0) > 0  # late answers refused by the sim
    _record(
        'slow filter callback 0.15 s',
        outcome='completed, exit 0',
        out_of_limits=0,
        lost=0,
        recovery_s=_recovery_time(run_dir, baseline, 3.2),
        deadline_misses=m['deadline_misses'],
        filter_rejected=0,
        gap_resets=0,
    )


# ---- process faults ------------------------------------------------------------------------
@pytest.mark.multiprocess
@pytest.mark.parametrize(
    'role', ['hinf_filter', 'predictor', 'stewart_controller', 'wave_sim', 'recorder']
)
def test_kill9_is_detected_within_1s_and_the_run_stops_safely(role: str, tmp_path: Path) -> None:
    # the recorder is killed later, once it has written chunks (it flushes every flush_period_s = 1 s wall)
    kill_at = 4.0 if role == 'recorder' else 1.0
    cfg = load_config(
        overrides={
            'run': {'duration_s': 300.0, 'warmup_s': 1.0, 'seed': SEED, 'report': False},
            'faults': {'kill_role': role, 'kill_at_s': kill_at, 'jitter_s': 2.0},
        }
    )
    m = run_experiment(cfg, tmp_path, run_id='kill', progress=False, quiet=True)
    inj = m['fault_injected']
    assert inj['role'] == role and inj['kill_at_s'] == fault_times(cfg.faults, SEED).kill
    assert inj['sim_time_s'] >= inj['kill_at_s']
    assert m['exit_code'] == 1
    assert m['fault'] == f'node {role} died with exit code -9' and '\n' not in m['fault']
    detected = m['fault_detected_monotonic'] - inj['monotonic']
    assert 0.0 <= detected <= 1.0, (
        f'dead {role} detected after {detected:.2f} s (must be within 1 s)'
    )
    saved = json.loads((tmp_path / 'kill' / 'metrics.json').read_text())
    assert saved['fault'] == m['fault']
    assert all(code is not None for code in m['exit_codes'].values())
    run_dir = tmp_path / 'kill'
    if role == 'recorder':
        assert 'recover' in m['bag_note'] and needs_recovery(run_dir)
        recover(run_dir)
        assert not needs_recovery(run_dir)
    counts = _counts(run_dir)  # the bag is readable
    assert counts.get('/deck/pose_true', 0) > 0
    ticks_before_kill = int(inj['sim_time_s'] * RATE_HZ)
    lost = max(
        0, ticks_before_kill - counts['/deck/pose_true']
    )  # sim ticks published before the kill, not in the bag
    if role != 'recorder':
        assert lost == 0
    s = load_series(run_dir, use_cache=False)
    legs = leg_metrics(s, cfg.geometry, 1.0 / cfg.run.control_rate_hz)
    assert legs['commands_out_of_limits'] == 0
    _record(
        f'kill -9 {role}',
        outcome=f'exit 1, detected in {detected:.2f} s',
        out_of_limits=0,
        lost=lost,
        recovery_s=math.nan,
        deadline_misses=None,
        filter_rejected=None,
        gap_resets=None,
        kill_at_s=inj['kill_at_s'],
    )


@pytest.mark.multiprocess
@pytest.mark.parametrize('role', ['hinf_filter', 'predictor'])
def test_kill9_with_restart_the_run_goes_on_within_limits(role: str, baseline: Path) -> None:
    """run.restart_dead_nodes: the dead node is restarted, the lockstep sim holds the last command
    through the gap (counted deadline misses), the controller keeps its limiter state, the run ends
    normally and metrics.json lists the restart."""
    out = baseline.parent
    cfg = _cfg(
        {'kill_role': role, 'kill_at_s': 3.0},
        run={'restart_dead_nodes': True, 'deadline_timeout_s': 0.5},
    )
    m = run_experiment(cfg, out, run_id=f'restart_{role}', progress=False, quiet=True)
    run_dir = out / f'restart_{role}'
    assert m['exit_code'] == 0, m.get('error')
    assert [(r['role'], r['exit_code']) for r in m['restarts']] == [(role, -9)]
    assert m['restarts'][0]['sim_time_s'] >= 3.0
    assert all(code == 0 for code in m['exit_codes'].values()), m[
        'exit_codes'
    ]  # the new process stopped cleanly
    assert m['legs']['commands_out_of_limits'] == 0
    assert m['sim_stats']['ticks'] == TICKS
    counts = _counts(run_dir)
    for topic in SIM_TOPICS:
        assert counts[topic] == TICKS, (topic, counts[topic])  # nothing lost from the bag
    assert 0 < m['deadline_misses'] < TICKS // 4  # the gap, held by the simulator
    assert counts['/stewart/leg_command'] >= TICKS - m['deadline_misses']
    # the restarted node came back and served the rest of the run
    name = '/wave_predictor' if role == 'predictor' else '/hinf_filter'
    assert int(_last_diag(run_dir)[name]['accepted']) > 0
    log = (run_dir / 'logs' / f'{role}.log').read_text()
    assert 'restart 1 of at most' in log
    s = load_series(run_dir, use_cache=False)
    late = s['cmd_t'] > DURATION_S - 2.0  # the loop is closed again at the end
    assert late.sum() >= 2.0 * RATE_HZ - 1
    _record(
        f'kill -9 {role}, restart_dead_nodes',
        outcome='restarted, exit 0',
        out_of_limits=0,
        lost=0,
        recovery_s=math.nan,
        deadline_misses=m['deadline_misses'],
        filter_rejected=None,
        gap_resets=None,
    )
