"""The default chain with a causal predictor, closed loop: the number the project is about.

The oracle test (test_graph_inprocess.py) checks the graph and the compensation law; this one
pins what a causal predictor achieves through the whole default chain (motion sensor with its
interference lines -> H-infinity 'lines' filter -> ar_short with forecast fusion -> controller ->
actuators), in-process, 45 s of Beaufort 4 (30 s scored after a 15 s warm-up: ar_short is
healthy after its 10 s memory, the filter's slowest notch has settled to 30 %).

The seed (6) is none of the seeds the defaults were tuned or measured on (1-5). Bounds, from the
3-seed matrix in docs/experiments.md (Beaufort 4, filter in, ar_short: heave 91-92 %, roll and
pitch 92-97 %, pad pitch 0.05-0.06 deg RMS) less a margin for the short scoring window (30 s
instead of 60-120 s: about 8 dominant wave periods, so the RMS ratios scatter by a few points
from seed to seed): heave, roll and pitch reduction >= 85 %, pad pitch <= 0.15 deg RMS. A chain
that lets the interference through, or loses the filter delay from the lead time, or a predictor
no better than persistence (60 % heave) fails them.
"""

from __future__ import annotations

from pathlib import Path

from wave_bringup.config import load_config
from wave_bringup.graph import InProcessGraph
from wave_bringup.report import motion_metrics
from wave_bringup.series import load_series


def test_default_chain_with_a_causal_predictor_compensates_beaufort_4(
    ros_domain_id: int, tmp_path: Path
) -> None:
    cfg = load_config(
        overrides={
            'run': {'duration_s': 45.0, 'warmup_s': 15.0, 'seed': 6},
            'sea': {'preset': 'beaufort_4'},
        }
    )
    assert (
        cfg.run.predictor == 'ar_short'
        and not cfg.filter.bypass
        and cfg.filter.design.form == 'lines'
    )
    with InProcessGraph(cfg, ros_domain_id, run_dir=tmp_path) as g:
        g.run(wall_timeout_s=900)
        stats = g.nodes['wave_sim'].stats()
        ctrl = g.nodes['stewart_controller']
        filt = g.nodes['hinf_filter']
        tau_ctrl = ctrl.controller.lead_time_s
    assert stats['deadline_misses'] == 0 and stats['commands_rejected'] == 0
    # the controller's lead time carries the filter's band delay (tens of ms, not 0)
    assert 0.005 <= filt.delay_s <= 0.05
    assert abs(ctrl.cfg.filter_delay_s - filt.delay_s) <= 1e-12
    assert tau_ctrl >= 0.152 + 0.05 + 0.01 + filt.delay_s - 1e-9
    m = motion_metrics(load_series(tmp_path), cfg.run.warmup_s, cfg.controller.pad_height_m)
    red = m['reduction_pct']
    assert red['heave'] >= 85.0, m
    assert red['roll'] >= 85.0, m
    assert red['pitch'] >= 85.0, m
    assert m['platform_rms']['pitch_deg'] <= 0.15, m
