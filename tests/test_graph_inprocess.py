"""The full closed loop in one process: real nodes, one Context, one executor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wave_bringup.config import load_config
from wave_bringup.graph import InProcessGraph
from wave_bringup.report import motion_metrics
from wave_bringup.series import load_series


@pytest.mark.parametrize('multithreaded', [False])
def test_closed_loop_in_process_compensates_heave(
    ros_domain_id: int, tmp_path: Path, multithreaded: bool
) -> None:
    """Every real node (sim, H-infinity filter, predictor, controller, recorder) in one process.

    The predictor is the oracle, so the assertion checks the graph, the lockstep protocol, the
    compensation law and the physics, independent of how well a causal predictor forecasts
    (that is scored by the predictor league and the compare matrix).
    """
    cfg = load_config(
        overrides={'run': {'duration_s': 30.0, 'warmup_s': 10.0, 'seed': 3, 'predictor': 'oracle'}}
    )
    with InProcessGraph(cfg, ros_domain_id, run_dir=tmp_path, multithreaded=multithreaded) as g:
        g.run(wall_timeout_s=600)
        sim = g.nodes['wave_sim']
        stats = sim.stats()
    assert stats['deadline_misses'] == 0
    assert stats['ticks'] == int(round(30.0 * cfg.run.control_rate_hz)) + 1
    s = load_series(tmp_path)
    # every tick published one true deck pose and got exactly one command
    assert len(s['true_t']) == stats['ticks']
    assert len(s['cmd_t']) == stats['ticks']
    np.testing.assert_array_equal(np.unique(s['cmd_t']), s['cmd_t'])
    m = motion_metrics(s, cfg.run.warmup_s, cfg.controller.pad_height_m)
    deck, plat = m['deck_rms']['heave_m'], m['platform_rms']['heave_m']
    assert deck > 0.05, 'Beaufort 4 must move the deck'
    assert plat < 0.2 * deck, (
        f'platform heave RMS {plat:.4f} m is not below 20 % of the deck {deck:.4f} m'
    )


#: The step test runs with the filter in: the default 'lines' form passes DC (F(0) = 1), so the
#: controller's deck estimate follows the step (the paper-form band-pass blocked DC and handed the
#: controller a deck that drifted back to zero: the pad stayed off its set-point by the step,
#: issue 13 item 6). True runs it bypassed, with the interference lines switched off.
STEP_FILTER_BYPASS = False


def test_step_scenario_deck_steps_and_pad_returns_to_its_set_point(tmp_path: Path) -> None:
    """``run.scenario: step`` in the real graph: the deck steps by ``step_height_m``, the pad returns.

    Persistence is the predictor: it is exact on a constant, so after the step the loop has no
    forecast error to hide behind. (The oracle would forecast the step as well: it reads the
    step target through its replica of the wave platform; it would hide the loop's delays.)

    Deck (/deck/pose_true heave): the wave platform ramps at most ``v = heave_speed_max_mps``
    (0.5 m/s) to the step and holds it; its position servo (60 rad/s) lags a ramp by v/60 ≈ 8 mm
    and takes that out within a few 1/60 s after the hold, so one second after the ramp the deck
    is at the step within 1 mm, it never moves faster than v, and the 10-90 % rise is 0.8·h/v
    (± one 20 ms tick).

    Pad (/platform/pose z − pad_height_m): a zero-order-hold forecast leaves the pad behind the
    ramp by v·(τ + dt) (τ the graph's lead time: sensor + filter + actuator delay + lag, dt one
    tick of hold). Forecast fusion (``predictor.fusion_alpha`` = α < 1, wave_predictor.fusion)
    averages the held values of the last ticks with weights α(1 − α)^i, i ticks old: on a ramp
    that is a further lag of dt·Σ i·α(1 − α)^i = dt·(1 − α)/α (47 ms at α = 0.3; 0 at α = 1).
    The peak deviation is at most v·(τ + dt + dt·(1 − α)/α) (+ the 5 % band for noise). Once the
    deck holds, the error is gone after the loop's delays (τ + dt·(1 − α)/α) and the lag's tail
    (3·T_lag, e^-3 < 5 %): the pad is within 5 % of the step from
    ``step_time + h/v + τ + dt·(1 − α)/α + 3·T_lag`` on. Measured with the filter in and α = 0.3
    at seeds 2, 5, 9: peak 0.157-0.160 m against 0.177 m (at α = 1, seed 2: 0.135 m against
    v·(τ + dt) + band = 0.154 m), back in the band for good 1.24-1.26 s after the step against
    about 1.43 s, the worst deviation after it 8-14 mm against the 25 mm band. Its mean over the
    last 2 s is within 1 % of the step: a DC error in the chain (what a DC-blocking filter makes)
    would show there. Before the step the pad is inside the same band (12-15 mm measured: the
    filter's line notches are still settling, slowest 0.9 Hz time constant 7.75 s at the initial
    ω0), so the band measures the step response.

    The filter is in (``STEP_FILTER_BYPASS = False``) with the default sensor: the MRU's
    interference lines (3 × 1 cm at 0.9/1.7/3.3 Hz) are in the measurement and removing them is
    the filter's job. Bypassed, they would reach the legs unfiltered and alone move the pad by
    ±2.9 cm (measured, over the 2.5 cm band of a 0.5 m step), so ``STEP_FILTER_BYPASS = True``
    switches them off (the 5 mm white noise stays).
    """
    from wave_bringup.graph import lead_time_parts
    from wave_bringup.orchestrator import Orchestrator
    from wave_bringup.report import render_report
    from wavecomp_common.domain import lease_domain

    quiet = {'interference_amp_heave_m': 0.0, 'interference_amp_angle_deg': 0.0}
    cfg = load_config(
        overrides={
            'run': {
                'duration_s': 12.0,
                'warmup_s': 2.0,
                'seed': 2,
                'predictor': 'persistence',
                'scenario': 'step',
                'step_time_s': 4.0,
            },
            'filter': {'bypass': STEP_FILTER_BYPASS},
            'sensor': quiet if STEP_FILTER_BYPASS else {},
        }
    )
    h, ts = cfg.run.step_height_m, cfg.run.step_time_s
    assert h == 0.5  # the configured default is what is tested
    with lease_domain() as lease:  # the run directory as the orchestrator lays it out
        orchestrator = Orchestrator(cfg, tmp_path, run_id='run', domain=lease, progress=False)
        orchestrator.prepare()  # config.yaml (the report reads it), params files
        run_dir = orchestrator.run_dir
        with InProcessGraph(cfg, lease.domain_id, run_dir=run_dir) as g:
            g.run(wall_timeout_s=600)
            stats = g.nodes['wave_sim'].stats()
    assert stats['deadline_misses'] == 0
    s = load_series(run_dir)

    v, dt, lag = (
        cfg.wave_platform.heave_speed_max_mps,
        1.0 / cfg.run.control_rate_hz,
        cfg.actuator.lag_s,
    )
    tau = sum(lead_time_parts(cfg).values())
    alpha = cfg.predictor.fusion_alpha
    fusion_lag = dt * (1.0 - alpha) / alpha  # mean age of the fused held values
    t_ramp = abs(h) / v
    t_d, z_d = s['true_t'], s['true'][:, 2]
    assert np.max(np.abs(z_d[t_d < ts])) <= 1e-3, 'the deck moved before the step'
    assert np.max(np.abs(np.diff(z_d) / np.diff(t_d))) <= v * (1 + 1e-6), (
        'the deck outran the platform limit'
    )
    held = t_d >= ts + t_ramp + 1.0
    assert np.max(np.abs(z_d[held] - h)) <= 1e-3, (
        f'deck holds {np.mean(z_d[held]):.4f} m, step is {h} m'
    )

    band = 0.05 * abs(h)
    t_p, z_p = s['plat_t'], s['plat'][:, 2] - cfg.controller.pad_height_m
    t_settle = t_ramp + tau + fusion_lag + 3.0 * lag
    before, after = (t_p >= ts - 2.0) & (t_p < ts), t_p >= ts + t_settle
    assert np.max(np.abs(z_p[before])) <= band, 'the pad is off its set-point before the step'
    peak = np.max(np.abs(z_p[t_p >= ts]))
    assert peak <= v * (tau + dt + fusion_lag) + band, f'pad peak {peak:.3f} m'
    worst = np.max(np.abs(z_p[after]))
    assert worst <= band, (
        f'pad {worst * 100:.1f} cm off its set-point {t_settle:.2f} s after the step'
    )
    tail = np.mean(z_p[t_p >= t_p[-1] - 2.0])
    assert abs(tail) <= 0.01 * abs(h), f'pad holds {tail * 100:.2f} cm off its set-point'

    page = render_report(run_dir, frames=False)  # Fig. 10 of the report of this run
    summary = json.loads((page.parent / 'summary.json').read_text())
    assert summary['errors'] == {}
    assert (
        'fig10_step.png' in summary['figures']
        and (page.parent / 'fig10_step.png').stat().st_size > 0
    )
    st = summary['fig10']
    assert st['step_height_m'] == h and abs(st['deck_final_m'] - h) <= 1e-3
    assert st['deck_rise_time_s'] == pytest.approx(0.8 * t_ramp, abs=dt + 1e-9)
    assert st['pad_settling_time_s'] <= t_settle
    assert st['pad_peak_deviation_m'] == pytest.approx(peak)
