"""``wavecomp report RUN_DIR``: the command line of the report (``report_main``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from wave_bringup.landing import LandingLimits
from wavecomp_common.config import ConfigError

from .analysis import landing_limits_of
from .render import render_report
from .run import ReportError, run_config


def add_landing_limit_args(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The landing-window limit options that :func:`limits_from_args` reads (report, compare)."""
    p.add_argument('--roll-limit-deg', type=float, help='landing limit on |roll| (default 2.5)')
    p.add_argument('--pitch-limit-deg', type=float, help='landing limit on |pitch| (default 1.5)')
    p.add_argument(
        '--heave-rate-limit-mps', type=float, help='landing limit on |heave velocity| (default 1.0)'
    )
    p.add_argument(
        '--min-window-s', type=float, help='minimum quiescent window that counts (default 0)'
    )
    return p


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp report',
        description='Render RUN_DIR/report/index.html and its figures (the paper\'s Figs. 7, 8, 10-13, '
        'prediction, legs, landing window, platform frames) from the run\'s bag.',
    )
    p.add_argument(
        'run_dir',
        type=Path,
        metavar='RUN_DIR',
        help='run directory (config.yaml + <run_id>_0.mcap)',
    )
    p.add_argument('--no-frames', action='store_true', help='skip the TinyRenderer frames and GIF')
    p.add_argument(
        '--from-bag', action='store_true', help='ignore series.npz and decode the bag again'
    )
    add_landing_limit_args(p)
    return p


def limits_from_args(args: argparse.Namespace, cfg: Any = None) -> LandingLimits:
    """Landing limits from the CLI flags over the config's (or the default) limits."""
    return landing_limits_of(
        cfg,
        roll_deg=args.roll_limit_deg,
        pitch_deg=args.pitch_limit_deg,
        heave_rate_mps=args.heave_rate_limit_mps,
        min_quiescent_s=args.min_window_s,
    )


def report_main(argv: list[str] | None = None) -> int:
    """``wavecomp report RUN_DIR [--no-frames] ...``: 0 = written, 1 = a section failed, 2 = no report."""
    args = build_parser().parse_args(argv)
    try:
        cfg, _resolved, _notes = run_config(args.run_dir)
        limits = limits_from_args(args, cfg)
        page = render_report(
            args.run_dir, frames=not args.no_frames, limits=limits, use_cache=not args.from_bag
        )
    except (ReportError, ConfigError) as exc:
        print(f'wavecomp report: {exc}', file=sys.stderr)
        return 2
    summary = json.loads((page.parent / 'summary.json').read_text())
    print(page)
    return 1 if summary['errors'] else 0
