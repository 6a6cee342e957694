"""``wavecomp report``: figures from the bag alone; the same report after deleting series.npz.

The run directories here are synthesised without the node graph, but with the real pieces of
a run: the config is an ExperimentConfig, the deck motion comes from wave_sim's
DeckMotionModel and MotionSensor, the filtered pose from hinf_filter's HinfFilterBank, the leg
commands from the Stewart inverse kinematics, and everything is written as CDR messages into a
rosbag2 MCAP bag by wave_bringup.bag.writer.BagWriter (what the recorder writes), so the report
decodes a real bag. The pad's residual motion is that of a controller whose deck estimate lags
the truth by ``LAG_S`` (so its size is known: ~ω·LAG_S of the deck motion).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from wave_bringup.config import ExperimentConfig, config_dict
from wave_bringup.landing import LandingLimits
from wave_bringup.report.analysis import prediction_metrics
from wave_bringup.report.run import run_config

LAG_S = 0.08  #: lag of the synthetic controller's deck estimate [s]
PRED_ERR = 0.05  #: synthetic prediction error std at the end of the horizon, × std(deck)

OFFERED = [
    {
        'history': 'unknown',
        'depth': 0,
        'reliability': 'reliable',
        'durability': 'volatile',
        'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807},
        'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False,
    }
]


def _stamp(header: Any, t: float) -> None:
    ns = int(round(t * 1e9))
    header.stamp.sec, header.stamp.nanosec = divmod(ns, 10**9)


def _pose_msg(t: float, v: np.ndarray) -> Any:
    from geometry_msgs.msg import PoseStamped

    from wavecomp_common.pose import vector_to_pose

    m = PoseStamped()
    _stamp(m.header, t)
    m.header.frame_id = 'world'
    vector_to_pose(v, m.pose)
    return m


def make_run(
    run_dir: Path,
    *,
    duration_s: float = 20.0,
    warmup_s: float = 4.0,
    seed: int = 3,
    scenario: str = 'sea',
    predictor: str = 'oracle',
    sea: str = 'beaufort_5',
) -> Path:
    """Synthesise a run directory (config.yaml, bag, metrics.json) like ``wavecomp run`` writes."""
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Path as PathMsg
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from hinf_filter.filter import HinfFilterBank
    from stewart_controller.compensation import platform_pose_in_deck
    from stewart_controller.kinematics import inverse_kinematics
    from wave_bringup.bag.msgdefs import type_hash
    from wave_bringup.bag.samples import Sample, cdr
    from wave_bringup.bag.writer import BagWriter
    from wave_bringup.config import build_config, config_dict, config_hash
    from wave_bringup.graph import filter_design, lead_time_parts
    from wave_bringup.orchestrator import save_json
    from wave_bringup.report import compute_metrics
    from wave_bringup.series import load_series
    from wave_sim.sensor import MotionSensor
    from wave_sim.ship import DeckMotionModel

    cfg = build_config(
        {
            'run': {
                'duration_s': duration_s,
                'warmup_s': warmup_s,
                'seed': seed,
                'predictor': predictor,
                'scenario': scenario,
                'step_time_s': 4.0,
            },
            'sea': {'preset': sea},
            'predictor': {'path_dt_s': 0.04},
        }
    )
    run_dir.mkdir(parents=True)
    run_id = run_dir.name
    parts = lead_time_parts(cfg)
    resolved = config_dict(cfg)
    resolved['_resolved'] = {
        'run_id': run_id,
        'config_hash': config_hash(cfg),
        'ros_domain_id': 0,
        'lead_time_parts_s': parts,
    }
    (run_dir / 'config.yaml').write_text(yaml.safe_dump(resolved, sort_keys=False))

    dt = 1.0 / cfg.run.control_rate_hz
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    model = DeckMotionModel(cfg.sea, cfg.ship, seed)

    def deck_at(tt: np.ndarray) -> np.ndarray:
        if scenario == 'step':
            h = cfg.run.step_height_m
            ramp = np.clip(
                (np.asarray(tt) - cfg.run.step_time_s) * 0.5 / abs(h), 0.0, 1.0
            )  # 0.5 m/s
            return np.stack([h * ramp, 0 * ramp, 0 * ramp], axis=-1)
        return model.motion(tt)

    hrp = deck_at(t)
    elev = model.elevation(t) if scenario == 'sea' else np.zeros_like(t)
    sensor = MotionSensor(cfg.sensor, dt, seed + 1)
    meas = np.array([sensor.measure(tk, x) for tk, x in zip(t, hrp)])
    bank = HinfFilterBank(filter_design(cfg))
    filt = np.array([bank.update(tk, z) for tk, z in zip(t, meas)])
    resid = hrp - deck_at(t - LAG_S)  # controller acting on a late estimate
    ref = cfg.controller.pad_height_m
    six = np.zeros((t.size, 6))
    deck6, pad6, filt6, meas6 = six.copy(), six.copy(), six.copy(), six.copy()
    deck6[:, 2:5], filt6[:, 2:5], meas6[:, 2:5] = hrp, filt, meas
    pad6[:, 2:5] = resid
    pad6[:, 2] += ref
    lengths = np.array(
        [inverse_kinematics(cfg.geometry, platform_pose_in_deck(d, p)) for d, p in zip(deck6, pad6)]
    )
    speeds = np.gradient(lengths, dt, axis=0)
    delay = cfg.actuator.delay_s
    js_pos = np.column_stack([np.interp(t - delay, t, lengths[:, i]) for i in range(6)])
    js_vel = np.gradient(js_pos, dt, axis=0)
    rng = np.random.default_rng(seed)
    n_h = int(round(cfg.predictor.horizon_s / cfg.predictor.path_dt_s)) + 1
    lead = np.arange(n_h) * cfg.predictor.path_dt_s
    input_delay = parts['sensor_delay_s'] + parts['filter_delay_s']
    sd = hrp.std(axis=0)

    topics = {
        '/clock': 'rosgraph_msgs/msg/Clock',
        '/wave/elevation': 'geometry_msgs/msg/PointStamped',
        '/deck/pose_true': 'geometry_msgs/msg/PoseStamped',
        '/deck/pose_measured': 'geometry_msgs/msg/PoseStamped',
        '/deck/pose_filtered': 'geometry_msgs/msg/PoseStamped',
        '/deck/pose_predicted': 'nav_msgs/msg/Path',
        '/stewart/leg_command': 'trajectory_msgs/msg/JointTrajectory',
        '/stewart/joint_states': 'sensor_msgs/msg/JointState',
        '/platform/pose': 'geometry_msgs/msg/PoseStamped',
    }
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    with BagWriter(run_dir, run_id, custom_data={'predictor': predictor, 'seed': str(seed)}) as w:
        for name, kind in topics.items():
            w.add_topic(name, kind, OFFERED, type_hash(kind))

        def put(topic: str, msg: Any, tk: float) -> None:
            # rclpy's serializer is 4x faster; it may pad JointTrajectory, whose exact bytes cdr() gives
            data = (
                cdr(Sample(topic, topics[topic], msg))
                if topic == '/stewart/leg_command'
                else serialize_message(msg)
            )
            w.write(topic, data, int(round(tk * 1e9)) + 1000)

        for k, tk in enumerate(t):
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(int(round(tk * 1e9)), 10**9)
            put('/clock', c, tk)
            e = PointStamped()
            _stamp(e.header, tk)
            e.point.z = float(elev[k])
            put('/wave/elevation', e, tk)
            put('/deck/pose_true', _pose_msg(tk, deck6[k]), tk)
            put('/deck/pose_measured', _pose_msg(tk, meas6[k]), tk)
            put('/platform/pose', _pose_msg(tk, pad6[k]), tk)
            js = JointState()
            _stamp(js.header, tk)
            js.name = [f'leg_{i}' for i in range(1, 7)]
            js.position, js.velocity = js_pos[k].tolist(), js_vel[k].tolist()
            js.effort = (2.6e3 * 9.81 / 6 + 1e3 * rng.standard_normal(6)).tolist()
            put('/stewart/joint_states', js, tk)
            put('/deck/pose_filtered', _pose_msg(tk, filt6[k]), tk)
            path = PathMsg()
            _stamp(path.header, tk)
            path.header.frame_id = 'world'
            future = deck_at(tk + lead - input_delay)
            future = (
                future
                + rng.standard_normal(future.shape) * sd * PRED_ERR * (lead / lead[-1])[:, None]
            )
            for i in range(n_h):
                v = np.zeros(6)
                v[2:5] = future[i]
                path.poses.append(_pose_msg(tk + lead[i], v))
            put('/deck/pose_predicted', path, tk)
            cmd = JointTrajectory()
            _stamp(cmd.header, tk)
            cmd.joint_names = [f'leg_{i}' for i in range(1, 7)]
            pt = JointTrajectoryPoint()
            pt.positions, pt.velocities = lengths[k].tolist(), speeds[k].tolist()
            cmd.points = [pt]
            put('/stewart/leg_command', cmd, tk)

    series = load_series(run_dir, use_cache=False)
    metrics = {'run_id': run_id, 'run_dir': str(run_dir), 'exit_code': 0}
    metrics.update(
        compute_metrics(series, cfg, parts, {'deadline_misses': 0, 'leg_saturation_stroke': 0}, 2.0)
    )
    save_json(run_dir / 'metrics.json', metrics)
    return run_dir


#: The sea run's warm-up and scored time [s], set by what Fig. 8 measures. The filter (form
#: 'lines') removes each interference line with an undamped internal model that starts from rest:
#: the residual at the line decays with the filter pole there, slowest at 0.9 Hz (time constant
#: 7.75 s for this run's ω0 = 2π/5.5, 12 s at the Beaufort-4 f0; :func:`_slowest_line_tau_s`). A
#: 20 s warm-up (the config default) is > 2.5 of them: the residual line power is e^(-2·20/7.75) =
#: -22 dB when scoring starts. The scored 24 s give Welch segments of 512 samples (10.24 s,
#: 0.1 Hz bins) instead of 256 at 16 s: the 0.2 Hz bins of 256 lump the deck's own 0.5-0.8 Hz
#: motion, which the notch passes by design, into the 0.9 Hz bin (-4.5 to -12 dB over seeds 1-7
#: even fully settled, against -15 to -19 dB with 512; seed 3 here: -18 dB).
SEA_WARMUP_S, SEA_SCORED_S = 20.0, 24.0


def _slowest_line_tau_s(cfg: Any) -> float:
    """Time constant [s] of the slowest notch of the run's filter (hinf_filter.design)."""
    from hinf_filter.design import design, line_time_constants_s
    from wave_bringup.graph import filter_design

    return max(line_time_constants_s(design(filter_design(cfg))))


@pytest.fixture(scope='module')
def sea_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(
        tmp_path_factory.mktemp('runs') / 'synth_sea',
        duration_s=SEA_WARMUP_S + SEA_SCORED_S,
        warmup_s=SEA_WARMUP_S,
    )


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_report_has_every_figure_drawn_from_the_bag(sea_run: Path) -> None:
    from wave_bringup.report import render_report
    from wave_bringup.series import load_series

    page = render_report(sea_run)
    out = sea_run / 'report'
    assert page == out / 'index.html'
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['errors'] == {}
    expected = {
        'fig07_spectrum.png',
        'fig08_hinf_filter.png',
        'fig11_pitch.png',
        'fig12_roll.png',
        'fig13_heave.png',
        'prediction_vs_true.png',
        'prediction_error_vs_horizon.png',
        'legs.png',
        'landing_window.png',
        'frames.png',
        'motion.gif',
    }
    assert set(summary['figures']) == expected
    for name in expected:
        assert (out / name).stat().st_size > 5000, name
        assert f'src="{name}"' in page.read_text()
    assert not (out / 'fig10_step.png').exists()  # not a step run
    text = page.read_text()
    for needle in ('Landing window', 'Metrics (after the warm-up)', 'reduction [%]', 'STANAG 4154'):
        assert needle in text

    # the numbers agree with the run's own metrics.json and with the physics of the synthetic run
    saved = json.loads((sea_run / 'metrics.json').read_text())
    m = summary['metrics']
    assert m['reduction_pct'] == pytest.approx(saved['reduction_pct'])
    assert m['prediction']['nrmse'] == pytest.approx(saved['prediction']['nrmse'])
    assert summary['prediction']['at_lead']['nrmse'] == pytest.approx(saved['prediction']['nrmse'])
    sp, arrays = summary['fig07'], _load_npz(out / 'figures.npz')
    series = load_series(sea_run)
    assert sp['hs_realised_m'] == pytest.approx(4 * np.std(series['elev']))
    # Eq. 26: m0 = 0.78/(4·3.11)·Hs²; the map to encounter frequency keeps the energy
    m0 = np.trapezoid(arrays['fig07.S_target'], arrays['fig07.omega_target'])
    m0_e = np.sum(arrays['fig07.S_encounter'] * np.diff(arrays['fig07.omega_encounter'])[0])
    assert m0 == pytest.approx(0.78 / (4 * 3.11) * sp['hs_target_m'] ** 2, rel=2e-3)
    assert m0_e == pytest.approx(m0, rel=2e-3)
    assert sp['encounter_peak_rad_s'] > sp['target_peak_rad_s']  # bow seas (heading 150°)
    # the pad lags the deck by LAG_S: residual ≈ 2 sin(ω LAG_S / 2) of the deck at the peak ω_e
    pk = sp['encounter_peak_rad_s']
    assert m['reduction_pct']['heave'] == pytest.approx(
        100 * (1 - 2 * math.sin(pk * LAG_S / 2)), abs=8.0
    )
    # the filter attenuates every interference tone (heave, roll, pitch) by more than 10 dB once
    # its line models have settled: the warm-up covers 2.5 time constants of the slowest (above)
    from wave_bringup.report import load_run

    tau = _slowest_line_tau_s(load_run(sea_run).cfg)
    assert SEA_WARMUP_S >= 2.5 * tau, tau
    for dof in ('heave', 'roll', 'pitch'):
        att = summary['fig08']['dofs'][dof]['attenuation_db']
        assert len(att) == 3 and all(v < -10.0 for v in att.values()), (dof, att)
    # NRMSE vs horizon: index 0 is (almost) exact, the error grows to PRED_ERR at the horizon
    nr = arrays['prediction.nrmse_heave']
    assert nr[0] < 0.01 and nr[-1] == pytest.approx(PRED_ERR, rel=0.3)
    assert np.all(arrays['prediction.nrmse_hold_heave'][10:] > nr[10:])
    # landing: the pad (10x smaller motion) is inside the limits far more than the deck
    land = summary['landing']
    assert land['pad']['inside_pct'] > land['deck']['inside_pct']
    assert summary['frames']['skipped_frames'] == 0
    assert arrays['frames.frame_times_s'].size == 40


def test_same_report_after_deleting_the_cached_arrays(sea_run: Path) -> None:
    """Delete only series.npz: the re-render decodes the bag and gives the same numbers/arrays."""
    from wave_bringup.report import render_report

    out = sea_run / 'report'
    render_report(sea_run, frames=False)
    first_summary = json.loads((out / 'summary.json').read_text())
    first = _load_npz(out / 'figures.npz')
    (sea_run / 'series.npz').unlink()
    render_report(sea_run, frames=False)
    assert (sea_run / 'series.npz').exists()  # rebuilt from the bag
    again = _load_npz(out / 'figures.npz')
    second_summary = json.loads((out / 'summary.json').read_text())
    assert sorted(first) == sorted(again) and len(first) > 40
    for k in first:
        np.testing.assert_array_equal(first[k], again[k], err_msg=k)
    for s in (first_summary, second_summary):
        s.pop('render_wall_s')
    assert first_summary == second_summary
    assert set(first_summary['figures']) >= {
        'fig07_spectrum.png',
        'fig13_heave.png',
        'landing_window.png',
    }


def test_step_run_draws_fig10(tmp_path: Path) -> None:
    from wave_bringup.report import render_report

    run = make_run(tmp_path / 'synth_step', duration_s=10.0, warmup_s=2.0, scenario='step')
    page = render_report(run, frames=False)
    summary = json.loads((page.parent / 'summary.json').read_text())
    assert summary['errors'] == {}
    assert 'fig10_step.png' in summary['figures'] and 'fig07_spectrum.png' not in summary['figures']
    st = summary['fig10']
    assert st['step_height_m'] == 0.5
    # deck ramps at 0.5 m/s for 1 s: 10-90 % takes 0.8 s. The pad, deck − deck(t − LAG_S), holds
    # 0.5 m/s × LAG_S = 4 cm during the ramp and falls linearly to 0 over LAG_S after it, so it
    # leaves the ±2.5 cm band for good at 1 s + LAG_S·(1 − 2.5/4). Tolerance: one 20 ms tick.
    assert st['deck_rise_time_s'] == pytest.approx(0.8, abs=0.021)
    assert st['pad_peak_deviation_m'] == pytest.approx(0.5 * LAG_S, abs=1e-6)
    assert st['pad_settling_time_s'] == pytest.approx(
        1.0 + LAG_S * (1 - 0.025 / (0.5 * LAG_S)), abs=0.021
    )
    assert 'Fig. 7 omitted' in page.read_text()


def test_encounter_spectrum_matches_a_long_record() -> None:
    """Independent check of the Fig. 7 encounter map: Welch of 1 h of wave_sim's elevation at the
    moving ship vs the ITTC target mapped by encounter_spectrum (±15 % over the energetic band)."""
    from wave_bringup.config import build_config
    from wave_bringup.report.analysis import _welch, encounter_spectrum
    from wave_sim.sea import resolved_hs_tp
    from wave_sim.ship import DeckMotionModel
    from wave_sim.spectra import spectrum

    cfg = build_config({'sea': {'preset': 'beaufort_5'}})
    t = np.arange(0.0, 3600.0, 0.1)
    eta = DeckMotionModel(cfg.sea, cfg.ship, 1).elevation(t)
    f, p = _welch(eta, 10.0, max_seg_s=200.0)
    hs, tp = resolved_hs_tp(cfg.sea)
    om = np.linspace(1e-3, 6 * 2 * math.pi / tp, 20001)
    edges = np.linspace(0.0, om[-1], 201)
    s_e = encounter_spectrum(
        om,
        spectrum('ittc_single', om, hs, tp),
        cfg.ship.speed_mps,
        math.radians(cfg.ship.heading_deg),
        edges,
    )
    centres = 0.5 * (edges[1:] + edges[:-1])
    band = (centres > 0.9) & (centres < 2.5)
    realised = np.interp(centres[band], 2 * math.pi * f, p / (2 * math.pi))
    np.testing.assert_allclose(realised, s_e[band], rtol=0.15)
    assert centres[np.argmax(s_e)] > 2 * math.pi / tp  # bow seas raise the frequency


def test_landing_summary_and_limits(sea_run: Path) -> None:
    from wave_bringup.report import landing_summary, load_run

    run = load_run(sea_run)
    default = landing_summary(run.series, run.cfg)
    assert default['limits'] == {
        'roll_deg': 2.5,
        'pitch_deg': 1.5,
        'heave_rate_mps': 1.0,
        'min_quiescent_s': 0.0,
    }
    loose = landing_summary(
        run.series, run.cfg, LandingLimits(roll_deg=90, pitch_deg=90, heave_rate_mps=20)
    )
    assert loose['deck']['inside_pct'] == 100.0 and loose['pad']['inside_pct'] == 100.0
    strict = landing_summary(run.series, run.cfg, LandingLimits(min_quiescent_s=5.0))
    assert strict['deck']['inside_pct'] <= default['deck']['inside_pct']
    assert default['deck']['total_s'] == pytest.approx(
        run.cfg.run.duration_s - run.cfg.run.warmup_s
    )


def test_report_cli(sea_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from wave_bringup.cli import main

    with pytest.raises(SystemExit) as e:
        main(['report', '--help'])
    assert e.value.code == 0
    assert '--no-frames' in capsys.readouterr().out
    copy = tmp_path / 'copy'
    shutil.copytree(sea_run, copy)
    # a run made by another code version: an unknown config key is ignored and named on the page
    raw = yaml.safe_load((copy / 'config.yaml').read_text())
    raw['sensor']['retired_key_s'] = 1.0
    (copy / 'config.yaml').write_text(yaml.safe_dump(raw, sort_keys=False))
    assert main(['report', str(copy), '--no-frames', '--pitch-limit-deg', '3']) == 0
    assert capsys.readouterr().out.strip() == str(copy / 'report' / 'index.html')
    summary = json.loads((copy / 'report' / 'summary.json').read_text())
    assert (
        summary['landing']['limits']['pitch_deg'] == 3.0 and 'motion.gif' not in summary['figures']
    )
    assert summary['errors'] == {} and 'sensor.retired_key_s' in summary['notes'][0]
    assert 'sensor.retired_key_s' in (copy / 'report' / 'index.html').read_text()
    assert main(['report', str(tmp_path / 'missing')]) == 2
    assert 'not a run directory' in capsys.readouterr().err


@pytest.fixture(scope='module')
def real_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 6 s run of the multi-process graph, with the report run_experiment renders at its end."""
    from wave_bringup.config import load_config
    from wave_bringup.experiment import run_experiment

    cfg = load_config(overrides={'run': {'duration_s': 6.0, 'warmup_s': 2.0, 'report': True}})
    out = tmp_path_factory.mktemp('real')
    m = run_experiment(cfg, out, run_id='real', progress=False, quiet=True)
    assert m['exit_code'] == 0, m.get('fault')
    return out / 'real'


@pytest.mark.multiprocess
def test_real_run_report_is_rebuilt_from_the_bag(real_run: Path) -> None:
    """The report of a real run; delete nothing but series.npz and the same report comes back."""
    from wave_bringup.report import render_report

    out = real_run / 'report'
    saved = json.loads((real_run / 'metrics.json').read_text())
    assert saved['report'] == str(out / 'index.html') and (out / 'index.html').exists()
    first_summary = json.loads((out / 'summary.json').read_text())
    assert first_summary['errors'] == {}
    assert set(first_summary['figures']) == {
        'fig07_spectrum.png',
        'fig08_hinf_filter.png',
        'fig11_pitch.png',
        'fig12_roll.png',
        'fig13_heave.png',
        'prediction_vs_true.png',
        'prediction_error_vs_horizon.png',
        'legs.png',
        'landing_window.png',
        'frames.png',
        'motion.gif',
    }
    assert first_summary['metrics']['reduction_pct'] == pytest.approx(saved['reduction_pct'])
    first = _load_npz(out / 'figures.npz')
    (real_run / 'series.npz').unlink()
    render_report(real_run)
    again = _load_npz(out / 'figures.npz')
    second_summary = json.loads((out / 'summary.json').read_text())
    assert sorted(first) == sorted(again)
    for k in first:
        np.testing.assert_array_equal(first[k], again[k], err_msg=k)
    for s in (first_summary, second_summary):
        s.pop('render_wall_s')
    assert first_summary == second_summary


def test_nrmse_is_undefined_for_a_dof_the_deck_does_not_move_in() -> None:
    """A heave-only record (the buoy): roll and pitch are exactly 0, so their NRMSE is NaN, not
    error / 0; the heave NRMSE is the error's RMS over the truth's std."""
    t = np.arange(0.0, 60.0, 0.02)
    true = np.zeros((t.size, 6))
    true[:, 2] = 0.3 * np.sin(0.6 * t)
    lead = 0.2
    pred = np.zeros((t.size, 21, 6))
    pred[:, :, 2] = 0.3 * np.sin(0.6 * (t[:, None] + np.arange(21) * 0.05)) + 0.003
    pred[:, :, 3:5] = 1e-4  # forecast noise on the angles the deck never has
    s = {'true_t': t, 'true': true, 'pred_t': t, 'pred': pred, 'pred_dt': np.array([0.05])}
    out = prediction_metrics(s, warmup_s=10.0, lead_s=lead, input_delay_s=0.0)
    assert math.isnan(out['nrmse']['roll']) and math.isnan(out['nrmse']['pitch'])
    keep = (t >= 10.0) & (t + lead <= t[-1])
    sd = np.std(0.3 * np.sin(0.6 * (t[keep] + lead)))
    # the Path pose at 0.2 s is the 4th (exact on the grid): error 3 mm plus the interpolation of
    # the truth between 20 ms samples (< 1e-5 m), so the NRMSE is 0.003 / sd to 1 %
    assert out['nrmse']['heave'] == pytest.approx(0.003 / sd, rel=0.01)


def test_a_past_run_on_a_record_that_is_gone_still_loads(tmp_path: Path) -> None:
    """The record span is checked when a run starts, not when its report is built: a run whose
    record was moved away (or is read on another machine) keeps its config."""
    data = config_dict(ExperimentConfig())
    data['sea']['record_csv'] = str(tmp_path / 'moved_away.csv')
    data['ship']['mode'] = 'direct'
    (tmp_path / 'config.yaml').write_text(yaml.safe_dump(data))
    cfg, _resolved, notes = run_config(tmp_path)
    assert cfg.sea.record_csv.endswith('moved_away.csv') and notes == []
