"""Offline evaluation: records (CSV, MCAP rosbag2, synthetic), causal streaming, NRMSE, the
predict-eval CLI (json structure, table, plot), retiming of join artefacts, the bench entry."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from wave_predictor import eval_cli
from wave_predictor.evaluate import (
    EvalError,
    Record,
    evaluate,
    join_artefacts,
    league_table,
    load_bag,
    load_csv,
    load_input,
    results_json,
    retime,
)


def _write_csv(path: Path, n: int = 1500, dt: float = 0.5, irregular: bool = False) -> Path:
    t = np.arange(n) * dt
    if irregular:
        t[700:] += dt  # one sample "missing" at a join
    y = np.cos(2 * np.pi * 0.1 * t) + 0.3 * np.sin(2 * np.pi * 0.17 * t)
    z = 0.5 * y
    np.savetxt(
        path,
        np.column_stack([t, y, z]),
        delimiter=',',
        header='t_s,heave_m,other',
        comments='',
        fmt='%.6f',
    )
    return path


def test_cli_on_a_small_csv_writes_json_table_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = _write_csv(tmp_path / 'rec.csv')
    out, png = tmp_path / 'res.json', tmp_path / 'res.png'
    code = eval_cli.main(
        [
            '--input',
            str(csv),
            '--predictor',
            'persistence,ar,fft_kalman,ls_ar_ref',
            '--horizons',
            '0.5,1,2',
            '--json',
            str(out),
            '--plot',
            str(png),
            '--quiet',
            '--set',
            'fft_kalman.update_period_s=5',
            '--set',
            'fft_kalman.min_window_s=20',
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert list(data) == ['persistence', 'ar', 'fft_kalman', 'ls_ar_ref']
    for scores in data.values():
        assert list(scores) == ['0.5', '1', '2'] and all(
            isinstance(v, float) and v >= 0 for v in scores.values()
        )
    assert data['ar']['1'] < 0.05 < data['persistence']['1']  # a two-tone record is predictable
    assert data['fft_kalman']['2'] < data['persistence']['2']
    said = capsys.readouterr()
    text = said.out
    assert 'predictor' in text and 'fft_kalman' in text and '2 s' in text
    assert png.stat().st_size > 10_000
    # where the time went (issue 18): each predictor's own, then the rest as a share of the wall
    line = next(ln for ln in said.err.splitlines() if ln.startswith('predict-eval: time in'))
    for name in ('persistence', 'ar', 'fft_kalman', 'ls_ar_ref'):
        assert re.search(rf'{name} \d+\.\d+ s \(\d+\.\d µs/sample\)', line), line
    rest, share, wall = re.search(r'itself (\S+) s \((\S+) % of (\S+) s\)', line).groups()
    # the share is printed to 0.1 %, the times to 1 ms (each off by up to half of that)
    tol = 0.05 + 100.0 * 0.0005 * (1.0 / float(wall) + float(rest) / float(wall) ** 2)
    assert 0.0 <= float(rest) <= float(wall) and float(share) == pytest.approx(
        100.0 * float(rest) / float(wall), abs=tol
    )


def test_evaluate_times_the_predictor_apart_from_the_scorer(tmp_path: Path) -> None:
    """predictor_s holds the build and every update/predict, no more than the whole call; the
    per-sample cost is that loop time over the samples (the fit of ls_ar_ref is counted in
    predictor_s, not in the per-sample cost)."""
    rec = load_csv(_write_csv(tmp_path / 'rec.csv'))
    for name in ('persistence', 'ls_ar_ref'):
        r = evaluate(rec, name, (0.5, 1.0))
        assert 0.0 < r.predictor_s <= r.total_s
        assert r.cost_us * 1e-6 * rec.t_s.size <= r.predictor_s * (1 + 1e-9)


def test_cli_column_selection_and_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = _write_csv(tmp_path / 'rec.csv', n=600)
    assert (
        eval_cli.main(
            [
                '--input',
                str(csv),
                '--predictor',
                'persistence',
                '--column',
                'other',
                '--horizons',
                '1',
                '--quiet',
                '--max-samples',
                '400',
            ]
        )
        == 0
    )
    assert 'column other' in capsys.readouterr().out
    assert eval_cli.main(['--input', str(csv), '--predictor', 'nope', '--quiet']) == 2
    assert (
        eval_cli.main(
            ['--input', str(csv), '--predictor', 'persistence', '--column', 'roll', '--quiet']
        )
        == 2
    )
    assert eval_cli.main(['--input', str(tmp_path / 'missing.csv'), '--quiet']) == 2
    assert (
        eval_cli.main(['--input', str(csv), '--predictor', 'oracle', '--quiet']) == 2
    )  # needs a model
    assert 'error' in capsys.readouterr().err


def test_streaming_is_causal(tmp_path: Path) -> None:
    """Scores do not change when the future beyond the largest horizon is replaced by garbage."""
    rec = load_csv(_write_csv(tmp_path / 'rec.csv', n=800))
    res = evaluate(rec, 'ar', [1.0], warmup_fraction=0.5)
    y2 = rec.y.copy()
    y2[700:] = 123.0
    rec2 = Record(rec.t_s, y2, rec.names, rec.t_s, y2, 'garbage-future')
    res2 = evaluate(rec2, 'ar', [1.0], warmup_fraction=0.5)
    n_ok = 700 - 400 - 3  # origins whose target is before sample 700
    assert np.array_equal(res.trace_pred[:n_ok], res2.trace_pred[:n_ok])


def test_nrmse_of_persistence_matches_the_closed_form(tmp_path: Path) -> None:
    """For y = cos(w t), persistence NRMSE(h)² = 2(1 − cos w h) on full periods."""
    t = np.arange(0, 2000, 0.25)
    w = 2 * np.pi * 0.05
    y = np.cos(w * t)[:, None]
    rec = Record(t, y, ('y',), t, y, 'cos')
    r = evaluate(rec, 'persistence', [1.0, 3.0], warmup_fraction=0.5)
    for h in (1.0, 3.0):
        assert r.nrmse[h] == pytest.approx(
            np.sqrt(2 * (1 - np.cos(w * h))), rel=5e-3
        )  # ends: not whole periods


def test_steps_protocol_and_retime_of_join_artefacts(tmp_path: Path) -> None:
    rec = load_csv(_write_csv(tmp_path / 'rec.csv', n=1500, irregular=True))
    assert join_artefacts(rec)
    rr = retime(rec)
    assert np.allclose(np.diff(rr.t_s), 0.5) and not join_artefacts(rr)
    a = evaluate(rr, 'ls_ar_ref', [0.5, 1.0], protocol='steps')
    b = evaluate(rr, 'ls_ar_ref', [0.5, 1.0], protocol='interp')
    assert a.nrmse[0.5] == pytest.approx(b.nrmse[0.5], rel=1e-3)  # 0.5 s is one whole step
    assert a.n_scored[1.0] > 0
    with pytest.raises(EvalError, match='positive'):
        evaluate(rr, 'ar', [0.0])


def test_steps_protocol_scores_long_horizons_on_coarsely_rounded_stamps(tmp_path: Path) -> None:
    """Stamps rounded to 0.1 ms at a true 20.005 Hz drift from k·median(dt) by k times the
    rounding (0.75 ms at 3 s): every horizon is still scored (was nan from 2 s on), and the one
    missing sample of a record still keeps its targets out (they would be a step late)."""
    n, f = 4000, 20.005
    t = np.round(np.arange(n) / f, 4)
    y = np.sin(2 * np.pi * 0.1 * t) + 0.2 * np.sin(2 * np.pi * 0.23 * t + 1.0)
    path = tmp_path / 'rounded.csv'
    np.savetxt(
        path, np.column_stack([t, y]), delimiter=',', header='t_s,heave_m', comments='', fmt='%.4f'
    )
    rec = load_csv(path)
    res = evaluate(rec, 'persistence', [0.5, 3.0, 5.0], protocol='steps')
    n_sc = n - n // 2
    for h in (0.5, 3.0, 5.0):
        k = int(round(h * f))
        assert res.n_scored[h] == n_sc - k and np.isfinite(res.nrmse[h])
    gap = load_csv(_write_csv(tmp_path / 'gap.csv', n=1500, irregular=True))  # sample 700 missing
    g = evaluate(gap, 'persistence', [1.0], protocol='steps')  # k = 2 steps of 0.5 s
    assert g.n_scored[1.0] == (1500 - 750) - 2  # the scored part lies after the gap: all regular
    early = evaluate(gap, 'persistence', [1.0], protocol='steps', warmup_fraction=0.4)
    assert early.n_scored[1.0] == (1500 - 600) - 2 - 2  # the 2 origins whose target spans it


def test_a_horizon_that_cannot_be_scored_is_said_and_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = _write_csv(tmp_path / 'rec.csv', n=200)  # 100 s; scored part 50 s
    args = ['--input', str(csv), '--predictor', 'persistence', '--horizons', '1,60', '--quiet']
    assert eval_cli.main(args) == 1
    captured = capsys.readouterr()
    assert 'not scored (nan): horizon(s) 60 s for persistence' in captured.err
    assert (
        eval_cli.main(['--input', str(csv), '--predictor', 'persistence', '--horizons', '1,2']) == 0
    )


def test_results_json_and_league_table_shapes(tmp_path: Path) -> None:
    rec = load_csv(_write_csv(tmp_path / 'rec.csv', n=500))
    res = [evaluate(rec, n, [0.25, 2.0]) for n in ('persistence', 'ar')]
    assert results_json(res).keys() == {'persistence', 'ar'}
    assert set(results_json(res)['ar']) == {'0.25', '2'}
    table = league_table(res, 'title').splitlines()
    assert table[0] == 'title' and table[1].startswith('predictor') and len(table) == 5


def _write_bag(path: Path, n: int = 1200, dt: float = 0.05) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from scipy.spatial.transform import Rotation

    ts = get_typestore(Stores.ROS2_JAZZY)
    pose_t = ts.types['geometry_msgs/msg/PoseStamped']
    hdr_t, time_t = ts.types['std_msgs/msg/Header'], ts.types['builtin_interfaces/msg/Time']
    point_t, quat_t, p_t = (
        ts.types['geometry_msgs/msg/Point'],
        ts.types['geometry_msgs/msg/Quaternion'],
        ts.types['geometry_msgs/msg/Pose'],
    )

    def msg(t: float, z: float, roll: float, pitch: float) -> object:
        q = Rotation.from_euler('xyz', [roll, pitch, 0.0]).as_quat()
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        return pose_t(
            header=hdr_t(stamp=time_t(sec=sec, nanosec=nsec), frame_id='world'),
            pose=p_t(
                position=point_t(x=0.0, y=0.0, z=z),
                orientation=quat_t(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_in = w.add_connection('/deck/pose_filtered', pose_t.__msgtype__, typestore=ts)
        c_tr = w.add_connection('/deck/pose_true', pose_t.__msgtype__, typestore=ts)
        for i in range(n):
            t = 10.0 + i * dt
            true = (
                np.sin(2 * np.pi * 0.2 * t),
                0.05 * np.cos(2 * np.pi * 0.15 * t),
                0.02 * np.sin(2 * np.pi * 0.25 * t),
            )
            lag = t - 0.1  # the filtered input lags 0.1 s
            filt = (
                np.sin(2 * np.pi * 0.2 * lag),
                0.05 * np.cos(2 * np.pi * 0.15 * lag),
                0.02 * np.sin(2 * np.pi * 0.25 * lag),
            )
            ns = int(round(t * 1e9))
            w.write(c_tr, ns, ts.serialize_cdr(msg(t, *true), pose_t.__msgtype__))
            w.write(c_in, ns, ts.serialize_cdr(msg(t, *filt), pose_t.__msgtype__))
    return path


def test_bag_input_reads_filtered_and_true_poses(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / 'run')
    rec = load_bag(bag)
    assert rec.names == ('heave', 'roll', 'pitch') and rec.t_s.size == 1200
    assert rec.t_s[0] == pytest.approx(10.0)
    assert rec.y[:, 1] == pytest.approx(0.05 * np.cos(2 * np.pi * 0.15 * (rec.t_s - 0.1)), abs=1e-9)
    assert rec.truth_y[:, 0] == pytest.approx(np.sin(2 * np.pi * 0.2 * rec.truth_t_s), abs=1e-9)
    mcap = next(bag.glob('*.mcap'))
    assert np.array_equal(load_bag(mcap).y, rec.y)  # the .mcap file itself works too
    out = tmp_path / 'bag.json'
    assert (
        eval_cli.main(
            [
                '--input',
                str(bag),
                '--predictor',
                'persistence,ar',
                '--column',
                'roll',
                '--horizons',
                '0.5,1',
                '--json',
                str(out),
                '--quiet',
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    # the truth is the true deck: the AR forecast of the (lagging) input is 0.1 s late
    assert data['ar']['1'] < data['persistence']['1']


class _Swell:
    """A deck model for synthetic records: one 10 s swell per channel, phase set by the seed."""

    def __init__(self, seed: int) -> None:
        self.phase = 0.1 * seed

    def motion(self, t: object) -> np.ndarray:
        w = 2.0 * np.pi / 10.0 * np.asarray(t, dtype=float)[:, None] + self.phase
        return np.sin(w) * np.array([0.5, 0.02, 0.01])


def test_synthetic_input_is_made_of_the_deck_model_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--synthetic streams the model handed in (``deck_model``, as wavecomp predict-eval hands in
    the simulator's); without one it exits 2 saying where synthetic records come from."""
    asked: list[tuple[str, int, str]] = []

    def factory(preset: str, seed: int, ship_mode: str) -> _Swell:
        asked.append((preset, seed, ship_mode))
        return _Swell(seed)

    out = tmp_path / 'syn.json'
    args = ['--synthetic', 'beaufort_3', '--duration-s', '200', '--rate-hz', '10', '--seed', '4']
    args += ['--predictor', 'ar,persistence', '--horizons', '0.5,2', '--json', str(out), '--quiet']
    assert eval_cli.main(args, deck_model=factory) == 0
    assert asked == [('beaufort_3', 4, 'vessel')]
    data = json.loads(out.read_text())
    # a pure sinusoid is an AR(2) exactly: the RLS AR forecasts it far better than persistence
    assert data['ar']['2'] < 0.05 < 0.5 < data['persistence']['2']
    rec = load_input('', synthetic='b', duration_s=20.0, rate_hz=10.0, seed=2, deck_model=factory)
    np.testing.assert_allclose(rec.y, _Swell(2).motion(np.arange(200) / 10.0), atol=0.0)
    assert isinstance(rec.model, _Swell)
    capsys.readouterr()
    assert eval_cli.main(args) == 2
    assert 'wavecomp predict-eval' in capsys.readouterr().err


def test_a_bom_header_is_read_and_a_constant_column_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A CSV saved with a UTF-8 byte-order mark (spreadsheets do) is read like one without; a
    constant column exits 2 (NRMSE = RMSE/std is undefined) instead of printing inf with rc 0."""
    t = np.arange(400) * 0.5
    plain = tmp_path / 'plain.csv'
    rows = ''.join(f'{a},{b:.6f}\n' for a, b in zip(t, np.sin(0.6 * t)))
    plain.write_text('t_s,heave\n' + rows)
    bom = tmp_path / 'bom.csv'
    bom.write_bytes(b'\xef\xbb\xbf' + plain.read_bytes())
    args = ['--predictor', 'persistence', '--horizons', '1', '--quiet']
    scores = []
    for src in (plain, bom):  # the scores, not the printed table (it has a timing column)
        out = tmp_path / f'{src.stem}.json'
        assert eval_cli.main(['--input', str(src), *args, '--json', str(out)]) == 0
        scores.append(json.loads(out.read_text()))
    assert scores[0] == scores[1] and np.isfinite(scores[0]['persistence']['1'])
    capsys.readouterr()
    const = tmp_path / 'const.csv'
    const.write_text('t_s,heave\n' + ''.join(f'{a},0.25\n' for a in t))
    assert eval_cli.main(['--input', str(const), *args]) == 2
    assert 'column heave: the record is constant (0.25)' in capsys.readouterr().err
