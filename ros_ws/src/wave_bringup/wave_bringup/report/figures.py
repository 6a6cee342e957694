"""The report's figures: one plotter per figure, each ``plot_*(analysis, path) -> path``.

Each plotter draws the dict its analysis in :mod:`wave_bringup.report.analysis` returned and
saves one PNG (110 dpi). The figures use the object-oriented matplotlib API (a
:class:`matplotlib.figure.Figure` saved by its Agg canvas, no pyplot state), so reports of
parallel runs (``wavecomp compare --jobs N``) can be rendered from threads.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import DOFS


def new_figure(
    rows: int = 1, cols: int = 1, size: tuple[float, float] = (9.0, 4.0), sharex: bool = False
) -> tuple[Any, Any]:
    """A constrained-layout figure of ``size`` inches and its axes, shape (rows, cols)."""
    # lazy: matplotlib takes ~1 s to import, and the analyses (imported with this package by
    # every `wavecomp run` for its metrics) must not pay for it when no figure is drawn
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    fig = Figure(figsize=size, layout='constrained')
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def save_figure(fig: Any, path: Path) -> Path:
    """Write ``fig`` to ``path`` (PNG, 110 dpi) and return the path."""
    fig.savefig(path, dpi=110)
    return path


def _shade_warmup(ax: Any, warmup_s: float, t0: float) -> None:
    if warmup_s > t0:
        ax.axvspan(
            t0, warmup_s, color='0.9', zorder=0, label=f'warm-up ({warmup_s:g} s, not scored)'
        )


def plot_spectrum(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(size=(8.0, 4.2))
    ax = ax[0, 0]
    if 'S_target' in a:
        ax.plot(
            a['omega_target'],
            a['S_target'],
            'k--',
            lw=1.2,
            label=f"target {a['spectrum']} S(ω), Hs = {a['hs_target_m']:.2f} m, Tp = {a['tp_target_s']:.2f} s",
        )
        if a['ship_speed_mps'] > 0:
            ax.plot(
                a['omega_encounter'],
                a['S_encounter'],
                'C0-',
                lw=1.5,
                label=f"target at encounter frequency S(ω_e) (U = {a['ship_speed_mps']:.2f} m/s, "
                f"heading {a['heading_deg']:g}°)",
            )
    ax.plot(
        a['omega_realised'],
        a['S_realised'],
        'C3-',
        lw=1.2,
        marker='.',
        ms=3,
        label=f"realised: Welch of /wave/elevation ({a['record_s']:.0f} s), Hs = {a['hs_realised_m']:.2f} m",
    )
    top = max(
        float(np.max(a['S_realised'])),
        float(np.max(a.get('S_encounter', [0.0]))),
        float(np.max(a.get('S_target', [0.0]))),
    )
    ax.set_xlim(
        0.0, min(float(a['omega_realised'][-1]), 4.0 * a.get('target_peak_rad_s', 1.5) + 1.0)
    )
    ax.set_ylim(0.0, 1.1 * top)
    ax.set_xlabel('frequency ω, ω_e [rad/s]')
    ax.set_ylabel('S [m²·s/rad]')
    ax.set_title(f"Fig. 7  Sea spectrum of the run ({a.get('preset', 'record')})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_filter(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(1, 2, size=(12.0, 4.2))
    t = a['t']
    ax[0, 0].plot(
        t, a['meas_heave'], color='0.6', lw=0.8, label='raw measurement (/deck/pose_measured)'
    )
    ax[0, 0].plot(t, a['filt_heave'], 'C0-', lw=1.3, label='H∞ filtered (/deck/pose_filtered)')
    ax[0, 0].plot(t, a['true_heave'], 'k--', lw=1.0, label='true deck (/deck/pose_true)')
    ax[0, 0].set_xlabel('time t [s]')
    ax[0, 0].set_ylabel('deck heave [m]')
    ax[0, 0].set_title('raw vs filtered deck heave' + (' (filter bypassed)' if a['bypass'] else ''))
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].grid(alpha=0.3)
    f = a['f_hz']
    ax[0, 1].semilogy(f[1:], a['P_meas'][1:], color='0.6', lw=1.0, label='raw')
    ax[0, 1].semilogy(f[1:], a['P_filt'][1:], 'C0-', lw=1.3, label='filtered')
    ax[0, 1].semilogy(f[1:], a['P_true'][1:], 'k--', lw=1.0, label='true')
    for k, tone in enumerate(a['tones_hz']):
        ax[0, 1].axvline(
            tone, color='C3', lw=0.8, ls=':', label='interference tones' if k == 0 else None
        )
    fmax = max(5.0, 1.5 * float(np.max(a['tones_hz']))) if len(a['tones_hz']) else 5.0
    vis = (f > 0) & (f <= fmax)
    lo = min(float(np.min(a[k][vis])) for k in ('P_meas', 'P_filt', 'P_true'))
    hi = max(float(np.max(a[k][vis])) for k in ('P_meas', 'P_filt', 'P_true'))
    ax[0, 1].set_xlim(0.0, fmax)
    if lo > 0 and hi > lo:
        ax[0, 1].set_ylim(lo / 3.0, hi * 3.0)
    ax[0, 1].set_xlabel('frequency f [Hz]')
    ax[0, 1].set_ylabel('PSD of heave [m²/Hz]')
    ax[0, 1].set_title('spectrum before / after the filter (Welch)')
    ax[0, 1].legend(fontsize=8)
    ax[0, 1].grid(alpha=0.3, which='both')
    fig.suptitle('Fig. 8  H∞ filter effect')
    return save_figure(fig, path)


def plot_step(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(size=(9.0, 4.2))
    ax = ax[0, 0]
    ax.plot(a['t_deck'], a['deck_heave'], 'C1-', lw=1.4, label='deck heave (wave platform)')
    ax.plot(a['t_pad'], a['pad_heave'], 'C0-', lw=1.4, label='platform (pad) heave − set-point')
    ax.axvline(
        a['step_time_s'], color='k', lw=0.8, ls=':', label=f"step of {a['step_height_m']:+.2f} m"
    )
    ax.axhspan(
        -a['band_m'], a['band_m'], color='C0', alpha=0.1, label=f"±{a['band_m'] * 100:.1f} cm band"
    )
    ax.set_xlabel('time t [s]')
    ax.set_ylabel('heave [m]')
    ax.set_title(
        f"Fig. 10  Heave step test: pad peak {a['pad_peak_deviation_m'] * 100:.1f} cm, "
        f"settles in {a['pad_settling_time_s']:.2f} s"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_motion(
    a: Mapping[str, Any], name: str, fig_no: int, path: Path, rms: Mapping[str, Any] | None
) -> Path:
    fig, ax = new_figure(size=(10.0, 3.8))
    ax = ax[0, 0]
    unit = a[f'unit_{name}']
    label_d, label_p = 'deck', 'platform (landing pad)'
    if rms:
        key = f'{name}_{unit}'
        label_d += f" (RMS {rms['deck_rms'][key]:.3g} {unit})"
        label_p += f" (RMS {rms['platform_rms'][key]:.3g} {unit}, reduction {rms['reduction_pct'][name]:.1f} %)"
    _shade_warmup(ax, a['warmup_s'], float(a['t_deck'][0]))
    ax.plot(a['t_deck'], a[f'deck_{name}'], 'C1-', lw=1.0, label=label_d)
    ax.plot(a['t_pad'], a[f'pad_{name}'], 'C0-', lw=1.0, label=label_p)
    ax.set_xlabel('time t [s]')
    what = f'{name} [{unit}]' if name != 'heave' else 'heave [m] (pad: about its set-point)'
    ax.set_ylabel(what)
    ax.set_title(f'Fig. {fig_no}  Deck vs platform {name}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper right')
    return save_figure(fig, path)


def plot_prediction(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(3, 1, size=(10.0, 7.0), sharex=True)
    for k, (name, _i, _s, unit) in enumerate(DOFS):
        axk = ax[k, 0]
        axk.plot(a['t_for'], a[f'true_{name}'], 'k-', lw=1.2, label='true deck')
        axk.plot(
            a['t_for'],
            a[f'pred_{name}'],
            'C2--',
            lw=1.2,
            label=f"predicted {a['controller_lead_s'] * 1e3:.0f} ms ahead "
            f"(NRMSE {a['at_lead']['nrmse'].get(name, float('nan')):.3f})",
        )
        axk.set_ylabel(f'{name} [{unit}]')
        axk.grid(alpha=0.3)
        axk.legend(fontsize=8, loc='upper right')
    ax[2, 0].set_xlabel('time the forecast is for [s]')
    ax[0, 0].set_title('Predicted vs true deck motion at the controller lead time τ')
    return save_figure(fig, path)


def plot_prediction_error(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(size=(8.0, 4.2))
    ax = ax[0, 0]
    for k, (name, _i, _s, _u) in enumerate(DOFS):
        ax.plot(a['lead_s'], a[f'nrmse_{name}'], f'C{k}-', lw=1.5, label=f'{name}: predictor')
        ax.plot(
            a['lead_s'], a[f'nrmse_hold_{name}'], f'C{k}:', lw=1.0, label=f'{name}: hold last value'
        )
    ax.axvline(
        a['controller_lead_s'],
        color='k',
        lw=0.8,
        ls='--',
        label=f"controller lead τ = {a['controller_lead_s'] * 1e3:.0f} ms",
    )
    ax.set_xlabel('horizon (Path pose index × dt) [s]')
    ax.set_ylabel('NRMSE = RMSE / std(true) [-]')
    ax.set_title('Prediction error vs horizon (after warm-up)')
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return save_figure(fig, path)


def plot_legs(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(2, 2, size=(12.0, 7.0))
    t = a['t_js']
    if t.size:
        for i in range(6):
            ax[0, 0].plot(t, a['js_pos'][:, i], lw=0.9, label=f'leg_{i + 1}')
            ax[0, 1].plot(t, a['js_vel'][:, i], lw=0.8)
            ax[1, 0].plot(t, a['js_eff'][:, i] / 1e3, lw=0.8)
    for y in (a['leg_min_m'], a['leg_max_m']):
        ax[0, 0].axhline(y, color='k', ls='--', lw=0.8)
    for y in (-a['speed_max_mps'], a['speed_max_mps']):
        ax[0, 1].axhline(y, color='k', ls='--', lw=0.8)
    for y in (-a['force_max_n'] / 1e3, a['force_max_n'] / 1e3):
        ax[1, 0].axhline(y, color='k', ls='--', lw=0.8)
    ax[0, 0].set(
        xlabel='time t [s]', ylabel='leg length [m]', title='measured leg lengths (dashed: stroke)'
    )
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 1].set(
        xlabel='time t [s]', ylabel='leg speed [m/s]', title='measured leg speeds (dashed: limit)'
    )
    ax[1, 0].set(
        xlabel='time t [s]', ylabel='leg force [kN]', title='actuator forces (dashed: limit)'
    )
    x = np.arange(1, 7)
    width = 0.27
    for k, (key, label) in enumerate(
        (
            ('stroke_limit_pct', 'at stroke end (command)'),
            ('speed_limit_pct', 'at speed limit (command)'),
            ('force_limit_pct', 'at force limit (measured)'),
        )
    ):
        if key in a:
            ax[1, 1].bar(x + (k - 1) * width, a[key], width, label=label)
    top = max(
        [
            float(np.max(a[k]))
            for k in ('stroke_limit_pct', 'speed_limit_pct', 'force_limit_pct')
            if k in a
        ]
        + [0.0]
    )
    ax[1, 1].set_ylim(0.0, max(1.0, 1.2 * top))
    ax[1, 1].set(xlabel='leg', ylabel='time at the limit [%]', title='saturation per leg')
    ax[1, 1].set_xticks(x)
    ax[1, 1].legend(fontsize=8)
    for axx in ax.ravel():
        axx.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_landing(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = new_figure(1, 2, size=(12.0, 3.8))
    lim = a['limits']
    for k, name in enumerate(('deck', 'pad')):
        if f'{name}_t' not in a:
            continue
        t, inside = a[f'{name}_t'], a[f'{name}_inside']
        ax[0, 0].fill_between(
            t,
            k + 0.1,
            k + 0.9,
            where=inside,
            step='mid',
            color='C2',
            lw=0,
            label='inside the limits' if k == 0 else None,
        )
        ax[0, 0].fill_between(
            t,
            k + 0.1,
            k + 0.9,
            where=~inside,
            step='mid',
            color='C3',
            alpha=0.35,
            lw=0,
            label='outside' if k == 0 else None,
        )
    ax[0, 0].set_yticks([0.5, 1.5], ['deck', 'pad'])
    ax[0, 0].set_ylim(0.0, 2.0)
    ax[0, 0].set_xlabel('time t [s]')
    ax[0, 0].set_title(
        f"landable time (roll ≤ {lim['roll_deg']:g}°, pitch ≤ {lim['pitch_deg']:g}°, "
        f"|ż| ≤ {lim['heave_rate_mps']:g} m/s, windows ≥ {lim['min_quiescent_s']:g} s)",
        fontsize=9,
    )
    ax[0, 0].legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.18), ncol=2)
    keys = (
        ('roll_pct', 'roll'),
        ('pitch_pct', 'pitch'),
        ('heave_rate_pct', '|ż|'),
        ('inside_pct', 'all (window)'),
    )
    x = np.arange(len(keys))
    for k, (name, color) in enumerate((('deck', 'C1'), ('pad', 'C0'))):
        if a.get(name):
            vals = [a[name][key] for key, _ in keys]
            bars = ax[0, 1].bar(x + (k - 0.5) * 0.38, vals, 0.38, color=color, label=name)
            ax[0, 1].bar_label(bars, fmt='%.1f', fontsize=7)
    ax[0, 1].set_xticks(x, [label for _, label in keys])
    ax[0, 1].set_ylim(0.0, 110.0)
    ax[0, 1].set_ylabel('time inside [%]')
    ax[0, 1].set_title('fraction of time inside each limit (after warm-up)')
    ax[0, 1].legend(fontsize=8)
    ax[0, 1].grid(alpha=0.3, axis='y')
    return save_figure(fig, path)
