"""Run metrics and the HTML report of one run, drawn from the run's bag alone (plus its resolved
``config.yaml``).

``wavecomp report RUN_DIR`` (and the end of every ``wavecomp run``) writes ``RUN_DIR/report/``:

* ``index.html``: the page (figures, metrics table, landing window, run parameters);
* the paper's figures: ``fig07_spectrum.png`` (target vs realised sea spectrum),
  ``fig08_hinf_filter.png`` (raw vs H∞-filtered deck heave, and their spectra),
  ``fig10_step.png`` (heave step test, ``run.scenario == 'step'`` only), ``fig11_pitch.png``,
  ``fig12_roll.png``, ``fig13_heave.png`` (deck vs platform);
* ``prediction_vs_true.png``, ``prediction_error_vs_horizon.png``, ``legs.png``,
  ``landing_window.png``, ``frames.png`` + ``motion.gif`` (TinyRenderer views of the platform);
* ``summary.json``: every number the page shows; ``figures.npz``: every array the figures plot.

Every number is recomputed from the recorded series (:func:`wave_bringup.series.load_series`,
cached in ``series.npz``: delete it and the same report is rebuilt from the bag); the run's
``metrics.json`` is :func:`compute_metrics` of the same series.

Modules, one concern each:

* :mod:`.run`: a run directory re-read (config.yaml re-parsed, lead time, series, metrics.json);
* :mod:`.analysis`: the numbers (the run metrics and one analysis per page section), numpy and
  scipy only;
* :mod:`.figures`: the matplotlib plotters (object-oriented API, Agg canvas, no pyplot state,
  so reports of parallel runs can be rendered from threads);
* :mod:`.frames`: the PyBullet TinyRenderer frames and GIF;
* :mod:`.page` with the template ``page.html``: the HTML page;
* :mod:`.render`: :func:`render_report`, which writes the directory; :mod:`.cli`: ``report_main``.

What this package may import: numpy, scipy, yaml, matplotlib (figures), PIL and pybullet (frames,
through :mod:`wave_sim.world`), the maths of wave_sim (spectra, sea) and stewart_controller, and
of wave_bringup the input side only (config, graph's lead time, series, landing). Not rclpy: a
report is made from files, without a ROS graph.
"""

from __future__ import annotations

from .analysis import (
    DEG,
    DOFS,
    compute_metrics,
    encounter_spectrum,
    filter_analysis,
    format_table,
    landing_analysis,
    landing_limits_of,
    landing_summary,
    leg_analysis,
    leg_metrics,
    motion_analysis,
    motion_metrics,
    prediction_analysis,
    prediction_metrics,
    spectrum_analysis,
    step_analysis,
)
from .cli import build_parser, limits_from_args, report_main
from .figures import (
    plot_filter,
    plot_landing,
    plot_legs,
    plot_motion,
    plot_prediction,
    plot_prediction_error,
    plot_spectrum,
    plot_step,
)
from .frames import frame_times, render_frames
from .page import FIGURES, render_page
from .render import REPORT_DIR, render_report
from .run import ReportError, RunData, load_run, run_config

__all__ = [
    'DEG',
    'DOFS',
    'FIGURES',
    'REPORT_DIR',
    'ReportError',
    'RunData',
    'build_parser',
    'compute_metrics',
    'encounter_spectrum',
    'filter_analysis',
    'format_table',
    'frame_times',
    'landing_analysis',
    'landing_limits_of',
    'landing_summary',
    'leg_analysis',
    'leg_metrics',
    'limits_from_args',
    'load_run',
    'motion_analysis',
    'motion_metrics',
    'plot_filter',
    'plot_landing',
    'plot_legs',
    'plot_motion',
    'plot_prediction',
    'plot_prediction_error',
    'plot_spectrum',
    'plot_step',
    'prediction_analysis',
    'prediction_metrics',
    'render_frames',
    'render_page',
    'render_report',
    'report_main',
    'run_config',
    'spectrum_analysis',
    'step_analysis',
]
