"""``wavecomp bench``'s table from given figures (no timing is measured here): the ratio to
physics alone, the recorder overhead and the CPU per tick per node and executor."""

from __future__ import annotations

import pytest

from wave_bringup.bench import format_bench, main


def _mp(wall: float, cpu: dict[str, float]) -> dict[str, object]:
    return {
        'wall_time_s': wall,
        'real_time_factor': 30.0 / wall,
        'deadline_misses': 0,
        'ticks': 1500,
        'process_usage': {r: {'cpu_s': c * 1.5, 'peak_rss_mib': 100.0} for r, c in cpu.items()},
        'cpu_ms_per_tick': cpu,
    }


def test_the_table_gives_the_ratio_to_physics_the_recorder_overhead_and_cpu_per_tick() -> None:
    res = {
        'duration_s': 30.0,
        'control_rate_hz': 50.0,
        'physics_hz': 250.0,
        'predictor': 'ar_short',
        'filter_bypass': False,
        'physics': {'wall_time_s': 0.75, 'real_time_factor': 40.0, 'cpu_real_time_factor': 41.0},
        'multiprocess': {
            'single': {
                'recorded': _mp(15.0, {'recorder': 3.5, 'wave_sim': 3.4}),
                'unrecorded': _mp(12.0, {}),
            },
            'events': {
                'recorded': _mp(7.5, {'recorder': 0.5, 'wave_sim': 2.0}),
                'unrecorded': _mp(6.0, {}),
            },
        },
    }
    text = format_bench(res)
    assert 'filter in the loop' in text.splitlines()[0]
    single = next(
        ln
        for ln in text.splitlines()
        if ln.startswith('multi-process lockstep + recorder [single]')
    )
    assert single.split()[-3:] == ['2.0x', '0.050', '0']  # RTF 30/15, ratio 2/40, no miss
    events = next(
        ln
        for ln in text.splitlines()
        if ln.startswith('multi-process lockstep + recorder [events]')
    )
    assert events.split()[-2] == '0.100'
    assert 'recorder overhead [single]: +25.0 % wall time' in text
    assert 'recorder overhead [events]: +25.0 % wall time' in text
    rec = next(ln for ln in text.splitlines() if ln.split()[:2] == ['recorder', '3.50'])
    assert rec.split()[1:3] == ['3.50', '0.50']
    assert next(ln for ln in text.splitlines() if ln.startswith('all nodes')).split()[2:] == [
        '6.90',
        '2.50',
    ]


def test_an_unknown_executor_is_refused_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse
    from pathlib import Path

    from wave_bringup.bench import add_arguments

    args = add_arguments(argparse.ArgumentParser()).parse_args(
        ['--executors', 'single,threads', '--json', str(Path('/nonexistent/x.json'))]
    )
    assert main(args) == 2
    assert 'threads' in capsys.readouterr().err


@pytest.mark.multiprocess
@pytest.mark.parametrize(
    'extra', [['--executor', 'events'], ['--executor', 'single', '--recorder']]
)
def test_the_ring_benchmark_runs_its_lockstep_and_reports(
    tmp_path: object, extra: list[str]
) -> None:
    """The stack-floor ring (wave_bringup.bench_ring) completes its lockstep ticks on either
    executor and writes its figures (their values are timings: only their presence is checked)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    out = Path(str(tmp_path)) / 'ring.json'
    cmd = [sys.executable, '-m', 'wave_bringup.bench_ring', '--ticks', '30', '--json', str(out)]
    r = subprocess.run([*cmd, *extra], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'Traceback' not in r.stderr
    fig = json.loads(out.read_text())
    assert fig['ticks'] == 30 and fig['processes'] == (5 if '--recorder' in extra else 4)
    assert fig['ticks_per_s'] > 0 and fig['cpu_ms_per_tick'] > 0
    assert fig['executor'] == extra[1] and r.stdout.startswith(f'ring [{extra[1]}, /clock')
