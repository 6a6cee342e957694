"""Verification report of the H-infinity filter, measured on the implementation.

``python -m hinf_filter.report --out DIR [--form lines|weighted|paper]`` (default: HinfConfig's
form, 'lines') prints

* the design (gamma_min, gamma, Riccati residual, H-infinity guarantees) at the configured f0 and
  at the dominant frequency of the simulated Beaufort-4 deck motion; for the 'lines' form, which
  has no stop band, |F| at DC and at the lines (exact zeros), the notch time constants, the pass
  band and the band delay instead of the stop-band bound;
* gain, phase lag and group delay across the wave band (0.05-0.4 Hz) and the stop band, for the
  H-infinity filter and for the least-lag Butterworth low-pass with the same stop band
  (|H| <= 0.05 for f >= 0.5 Hz), measured by feeding sine waves through
  :class:`~hinf_filter.filter.HinfFilterBank` / :class:`~hinf_filter.filter.ButterworthFilter`
  sample by sample (group delay from the measured phase at f(1 +- 1 %));
* the largest measured stop-band gain on a dense grid 0.5 Hz .. 0.996 Nyquist;
* time-domain errors on a Beaufort-4 record (raw, H-infinity, Butterworth vs the true motion);

and writes ``fig8_deck_heave.png`` (the paper's Fig. 8: raw vs filtered deck heave under
Beaufort 4 with interference), ``frequency_response.png`` and ``report.json`` to DIR.
The record is an argument (``make_report(..., record=)``, a :data:`RecordSource`): ``wavecomp
filter-report`` gives it the simulator's (wave_sim's DeckMotionModel + MotionSensor, seeded, from
wave_bringup.offline); ``python -m hinf_filter.report`` alone uses :func:`synthetic_record`, a
seeded stand-in (stated in the output). hinf_filter imports nothing of wave_sim.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.signal import welch

from hinf_filter.design import (
    STOP_BAND_GAIN,
    STOP_BAND_HZ,
    HinfConfig,
    design,
    filter_delay_s,
    line_time_constants_s,
    pass_band_max_hz,
    ss_response,
)
from hinf_filter.filter import (
    ButterworthDesign,
    ButterworthFilter,
    HinfFilterBank,
    butterworth_reference,
)

BankFactory = Callable[[], object]

WAVE_BAND_HZ = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25, 0.275, 0.3, 0.35, 0.4)
STOP_BAND_TABLE_HZ = (0.5, 0.6, 0.7, 0.9, 1.0, 1.7, 2.0, 3.3, 5.0, 10.0, 20.0, 24.9)


def sine_response(
    make_bank: BankFactory,
    freqs_hz: Sequence[float],
    dt_s: float,
    settle_s: float = 40.0,
    measure_s: float = 20.0,
    n_channels: int = 3,
) -> np.ndarray:
    """Complex gain of a filter bank at each frequency, measured by filtering unit sines.

    Each run feeds ``n_channels`` different frequencies (one per channel) to a fresh bank for
    ``settle_s`` plus an integer number of periods covering at least ``measure_s``; the output
    over that final window is least-squares fitted by ``a sin + b cos`` of the input frequency,
    the gain is ``a + j b`` (|.| gain, arg phase). Shape (len(freqs_hz),).
    """
    freqs = [float(f) for f in freqs_hz]
    out = np.empty(len(freqs), dtype=complex)
    for j in range(0, len(freqs), n_channels):
        fs = np.array(freqs[j : j + n_channels])
        m = fs.size
        fs_all = np.concatenate([fs, np.full(n_channels - m, fs[0])])
        t_meas = np.ceil(measure_s * fs_all) / fs_all
        n = int(math.ceil((settle_s + t_meas.max()) / dt_s)) + 1
        t = np.arange(n) * dt_s
        u = np.sin(2.0 * math.pi * fs_all[None, :] * t[:, None])
        bank = make_bank()
        y = np.empty_like(u)
        for k in range(n):
            y[k] = bank.update(t[k], u[k])
        for c in range(m):
            sel = t >= t[-1] - t_meas[c] + 0.5 * dt_s
            w = 2.0 * math.pi * fs_all[c] * t[sel]
            basis = np.column_stack([np.sin(w), np.cos(w)])
            a, b = np.linalg.lstsq(basis, y[sel, c], rcond=None)[0]
            out[j + c] = complex(a, b)
    return out


def sine_group_delay(
    make_bank: BankFactory, freqs_hz: Sequence[float], dt_s: float, rel: float = 0.01, **kw: float
) -> np.ndarray:
    """Group delay [s] from measured phases at f (1 -+ rel): -(phi+ - phi-) / (omega+ - omega-)."""
    f = np.asarray(freqs_hz, dtype=float)
    both = np.concatenate([f * (1.0 - rel), f * (1.0 + rel)])
    h = sine_response(make_bank, both, dt_s, **kw)
    dphi = np.angle(h[f.size :] / h[: f.size])
    return -dphi / (2.0 * math.pi * f * 2.0 * rel)


def lag_deg(h: complex) -> float:
    """Phase lag [deg] of a complex gain, in (-180, 180]."""
    return -math.degrees(math.atan2(h.imag, h.real))


class Record(NamedTuple):
    """A deck-motion record: times (n,), true and measured [heave, roll, pitch] (n, 3)."""

    t: np.ndarray
    true: np.ndarray
    measured: np.ndarray
    f0_hz: float
    source: str


#: (duration_s, dt_s, seed) -> a seeded Beaufort-4 record at the filter's sample period
RecordSource = Callable[[float, float, int], Record]


def synthetic_record(duration_s: float, dt_s: float, seed: int = 1) -> Record:
    """Stand-in: 60 wave-band sinusoids (PM-shaped around 1/5.5 Hz) + 0.9/1.7/3.3 Hz + noise."""
    t = np.arange(int(round(duration_s / dt_s))) * dt_s
    rng = np.random.default_rng(seed)
    fp = 1.0 / 5.5
    f = np.linspace(0.08, 0.45, 60)
    s = f**-5 * np.exp(-1.25 * (fp / f) ** 4)
    amp = np.sqrt(2.0 * s * (f[1] - f[0]))
    scale = np.array([0.5, math.radians(2.0), math.radians(1.0)]) / math.sqrt(np.sum(amp**2) / 2.0)
    true = np.zeros((t.size, 3))
    meas = np.zeros((t.size, 3))
    for c in range(3):
        ph = rng.uniform(0.0, 2.0 * math.pi, f.size)
        true[:, c] = scale[c] * np.sin(2.0 * math.pi * f[None, :] * t[:, None] + ph).dot(amp)
        tone = [0.05, math.radians(0.2), math.radians(0.2)][c]
        hf = sum(
            tone * np.sin(2.0 * math.pi * fi * t + rng.uniform(0, 2 * math.pi))
            for fi in (0.9, 1.7, 3.3)
        )
        meas[:, c] = true[:, c] + hf + rng.normal(0.0, [0.005, 3.5e-4, 3.5e-4][c], t.size)
    return Record(
        t,
        true,
        meas,
        fp,
        'synthetic stand-in (no sea model given): 60 PM-shaped wave-band '
        'sinusoids + 0.9/1.7/3.3 Hz interference + white noise',
    )


def run_bank(bank: object, rec: Record) -> np.ndarray:
    """Filter a whole record sample by sample, shape (n, 3)."""
    return np.array([bank.update(tk, zk) for tk, zk in zip(rec.t, rec.measured)])


def nrmse(est: np.ndarray, rec: Record, delay_s: float, warmup_s: float) -> np.ndarray:
    """RMS(est(t) - true(t - delay)) / std(true) per DOF, after ``warmup_s``."""
    dt = rec.t[1] - rec.t[0]
    d = max(0, int(round(delay_s / dt)))
    k0 = max(int(round(warmup_s / dt)), d)
    err = est[k0:] - rec.true[k0 - d : rec.t.size - d]
    return np.sqrt(np.mean(err**2, axis=0)) / np.std(rec.true[k0:], axis=0)


def butterworth_phase_delay(bw: ButterworthDesign, dt_s: float, f_hz: float) -> float:
    """Phase delay [s] of the Butterworth at f_hz with the phase unwrapped from DC."""
    f = np.linspace(1e-4, f_hz, 400)
    ph = np.unwrap(np.angle(ss_response(bw.discrete, np.exp(2j * math.pi * f * dt_s))))
    return float(-ph[-1] / (2.0 * math.pi * f_hz))


def _dense_stop_grid(dt_s: float) -> np.ndarray:
    nyq = 0.5 / dt_s
    return np.unique(
        np.concatenate([np.linspace(STOP_BAND_HZ, 2.0, 31), np.geomspace(2.0, 0.996 * nyq, 30)])
    )


def _fmt_row(f: float, h: complex, gd: float, hb: complex, gdb: float) -> str:
    return (
        f'{f:7.3f} | {abs(h):8.4f} {lag_deg(h):+8.1f} {gd:+8.2f} | '
        f'{abs(hb):8.4f} {lag_deg(hb):+8.1f} {gdb:+8.2f}'
    )


def make_report(
    cfg: HinfConfig,
    out: Path,
    duration_s: float = 600.0,
    seed: int = 1,
    quick: bool = False,
    record: RecordSource | None = None,
) -> dict[str, object]:
    """Compute, print and write the report (see module docstring); returns the numbers.

    ``record`` makes the Fig. 8 record (default :func:`synthetic_record`).
    """
    out.mkdir(parents=True, exist_ok=True)
    dt = cfg.sample_dt_s
    d = design(cfg)
    f0 = cfg.f0_hz
    bw = butterworth_reference(dt, f0)
    hinf: BankFactory = lambda: HinfFilterBank(cfg)  # noqa: E731
    butter: BankFactory = lambda: ButterworthFilter(bw, dt)  # noqa: E731
    kw = {'settle_s': 30.0, 'measure_s': 10.0} if quick else {}
    res: dict[str, object] = {
        'config': dataclasses.asdict(cfg),
        'design': d.summary(),
        'butterworth': {'order': bw.order, 'cutoff_hz': bw.cutoff_hz},
    }
    paper = design(dataclasses.replace(cfg, form='paper'))
    print(
        f'H-infinity deck-motion filter, form={cfg.form}, f0 = {f0:.4f} Hz '
        f'(omega0 = {cfg.omega0_rad_s:.4f} rad/s), dt = {dt} s, {d.order} states'
    )
    print(
        f'  gamma_min = {d.gamma_min:.6g}, gamma = {d.gamma:.6g} (margin {cfg.gamma_margin}), '
        f'Riccati residual = {d.riccati_residual:.2e}'
    )
    if cfg.form == 'lines':  # no stop band: exact zeros at the lines, DC and the band passed
        lines = np.array(cfg.lines_hz, dtype=float)
        taus = line_time_constants_s(d)
        res['lines'] = {
            'lines_hz': lines.tolist(),
            'gain_at_lines': np.abs(d.response(lines)).tolist(),
            'gain_dc': float(abs(d.response(0.0)[0])),
            'time_constants_s': list(taus),
            'pass_band_max_hz': pass_band_max_hz(cfg),
            'band_delay_s': filter_delay_s(cfg),
        }
        print(
            f'  H-inf guarantee: |1 - F(f0)| <= {d.bound_f0_error:.4f}; lines form: |F(0)| = '
            f"{res['lines']['gain_dc']:.6f}, |F| at the lines "
            + ', '.join(f'{f:g} Hz {g:.1e}' for f, g in zip(lines, res['lines']['gain_at_lines']))
            + '; notch time constants '
            + ', '.join(f'{x:.1f} s' for x in taus)
            + f" (a sine sweep at a line measures the residual after its settle time); pass band to "
            f"{res['lines']['pass_band_max_hz']:.2f} Hz, band delay {res['lines']['band_delay_s']:.4f} s"
        )
    else:
        print(
            f'  H-inf guarantees: |1 - F(f0)| <= {d.bound_f0_error:.4f}; '
            f'|F| <= {d.bound_stop_gain:.4f} for f >= {STOP_BAND_HZ} Hz'
        )
    print(
        f'  from the matrices at f0: gain {20 * math.log10(d.gain_f0):+.3f} dB, lag '
        f'{d.phase_lag_deg_f0:+.2f} deg, phase delay {d.phase_delay_s:+.4f} s, group delay '
        f'{d.group_delay_s:.3f} s; filter_delay_s() = {filter_delay_s(cfg):.4f} s'
    )
    print(
        f"  paper form (Eq. 4-9 plant only, same xi/sigma): gamma_min = {paper.gamma_min:.4g}, "
        f"gain at f0 {20 * math.log10(paper.gain_f0):+.2f} dB, max stop-band gain "
        f"{float(np.max(np.abs(paper.response(_dense_stop_grid(dt))))):.3f} (target <= {STOP_BAND_GAIN})"
    )
    print(
        f'Butterworth reference: order {bw.order}, cutoff {bw.cutoff_hz:.4f} Hz '
        f'(least-lag order with |H| <= {STOP_BAND_GAIN} above {STOP_BAND_HZ} Hz and +-1 dB at f0)'
    )

    freqs = sorted(set(WAVE_BAND_HZ) | {round(f0, 6)})
    table_f = np.array(freqs + list(STOP_BAND_TABLE_HZ))
    h_h = sine_response(hinf, table_f, dt, **kw)
    h_b = sine_response(butter, table_f, dt, **kw)
    gd_h = sine_group_delay(hinf, table_f, dt, **kw)
    gd_b = sine_group_delay(butter, table_f, dt, **kw)
    print('\nMeasured by sine sweeps through the implementation (lag > 0 = output behind input)')
    print('  f [Hz] |  H-inf: gain  lag[deg]   gd[s] |  Butterworth: gain lag[deg] gd[s]')
    for i, f in enumerate(table_f):
        if i == len(freqs):
            print('  -- stop band --')
        mark = '  <- f0' if abs(f - f0) < 1e-6 else ''
        print('  ' + _fmt_row(float(f), h_h[i], gd_h[i], h_b[i], gd_b[i]) + mark)
    i0 = int(np.argmin(np.abs(table_f - f0)))
    dense = _dense_stop_grid(dt)
    st_h = np.abs(sine_response(hinf, dense, dt, settle_s=20.0, measure_s=5.0))
    st_b = np.abs(sine_response(butter, dense, dt, settle_s=20.0, measure_s=5.0))
    print(
        f'\nDense stop-band sweep ({dense.size} frequencies, {dense[0]:.2f}-{dense[-1]:.2f} Hz): '
        f'max gain H-inf {st_h.max():.4f} at {dense[np.argmax(st_h)]:.2f} Hz, '
        f'Butterworth {st_b.max():.4f} at {dense[np.argmax(st_b)]:.2f} Hz'
    )
    meas = {
        'f0_hz': f0,
        'hinf_gain_f0_db': 20 * math.log10(abs(h_h[i0])),
        'hinf_lag_deg_f0': lag_deg(h_h[i0]),
        'hinf_group_delay_s_f0': float(gd_h[i0]),
        'butter_gain_f0_db': 20 * math.log10(abs(h_b[i0])),
        'butter_lag_deg_f0': butterworth_phase_delay(bw, dt, f0) * 360.0 * f0,
        'butter_group_delay_s_f0': float(gd_b[i0]),
        'hinf_stop_max': float(st_h.max()),
        'butter_stop_max': float(st_b.max()),
        'table': [
            {
                'f_hz': float(f),
                'hinf_gain': float(abs(a)),
                'hinf_lag_deg': lag_deg(a),
                'hinf_gd_s': float(g),
                'butter_gain': float(abs(b)),
                'butter_lag_deg': lag_deg(b),
                'butter_gd_s': float(gb),
            }
            for f, a, g, b, gb in zip(table_f, h_h, gd_h, h_b, gd_b)
        ],
    }
    print(
        f"At f0: H-inf lag {meas['hinf_lag_deg_f0']:+.2f} deg vs Butterworth "
        f"{meas['butter_lag_deg_f0']:+.1f} deg (unwrapped); gain {meas['hinf_gain_f0_db']:+.3f} dB "
        f"vs {meas['butter_gain_f0_db']:+.3f} dB"
    )
    res['measured'] = meas

    rec = (record or synthetic_record)(duration_s, dt, seed)
    cfg_run = dataclasses.replace(cfg, omega0_rad_s=2.0 * math.pi * rec.f0_hz)
    d_run = design(cfg_run)
    bw_run = butterworth_reference(dt, rec.f0_hz)
    y_h = run_bank(HinfFilterBank(cfg_run), rec)
    y_b = run_bank(ButterworthFilter(bw_run, dt), rec)
    warm = min(120.0, 0.3 * duration_s)
    tau_h = filter_delay_s(cfg_run)
    tau_b = butterworth_phase_delay(bw_run, dt, rec.f0_hz)
    e_raw, e_h, e_b = (
        nrmse(rec.measured, rec, 0.0, warm),
        nrmse(y_h, rec, tau_h, warm),
        nrmse(y_b, rec, tau_b, warm),
    )
    e_h0, e_b0 = nrmse(y_h, rec, 0.0, warm), nrmse(y_b, rec, 0.0, warm)
    e_hg = nrmse(y_h, rec, d_run.group_delay_s, warm)
    print(f'\nBeaufort-4 record ({rec.source}), {duration_s:.0f} s, f0 = {rec.f0_hz:.4f} Hz')
    print(
        f'  design at this f0: gamma_min {d_run.gamma_min:.4g}, gain {20 * math.log10(d_run.gain_f0):+.2f} dB, '
        f'lag {d_run.phase_lag_deg_f0:+.2f} deg, group delay {d_run.group_delay_s:.2f} s, '
        f'max stop gain {float(np.max(np.abs(d_run.response(dense)))):.4f}; Butterworth order '
        f'{bw_run.order}, phase delay {tau_b:.2f} s'
    )
    print('  NRMSE vs true motion [heave, roll, pitch] (after the delay each filter reports):')
    a2s = lambda v: np.array2string(v, precision=3)  # noqa: E731
    print(f'    raw measurement          {a2s(e_raw)}')
    print(f'    H-inf (delay {tau_h:.2f} s)     {a2s(e_h)}   (no delay: {a2s(e_h0)})')
    print(f'    Butterworth (delay {tau_b:.2f} s) {a2s(e_b)}   (no delay: {a2s(e_b0)})')
    print(f'    H-inf if its group delay {d_run.group_delay_s:.2f} s were added: {a2s(e_hg)}')
    res['record'] = {
        'source': rec.source,
        'f0_hz': rec.f0_hz,
        'design': d_run.summary(),
        'nrmse_raw': e_raw.tolist(),
        'nrmse_hinf': e_h.tolist(),
        'nrmse_hinf_no_delay': e_h0.tolist(),
        'nrmse_butter': e_b.tolist(),
        'nrmse_butter_no_delay': e_b0.tolist(),
        'nrmse_hinf_group_delay': e_hg.tolist(),
        'butter_delay_s': tau_b,
        'hinf_delay_s': tau_h,
    }
    _figures(out, rec, y_h, y_b, table_f, h_h, h_b, warm, bw_run)
    (out / 'report.json').write_text(json.dumps(res, indent=2, default=float))
    print(
        f'\nwrote {out / "fig8_deck_heave.png"}, {out / "frequency_response.png"}, {out / "report.json"}'
    )
    return res


def _figures(
    out: Path,
    rec: Record,
    y_h: np.ndarray,
    y_b: np.ndarray,
    f: np.ndarray,
    h_h: np.ndarray,
    h_b: np.ndarray,
    warm: float,
    bw: ButterworthDesign,
) -> None:
    import matplotlib  # lazy: matplotlib only when plotting

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    t = rec.t
    sel = (t >= warm) & (t < warm + 60.0)
    fig, ax = plt.subplots(2, 1, figsize=(10, 7))
    ax[0].plot(t[sel], rec.measured[sel, 0], color='0.6', lw=0.8, label='raw (measured)')
    ax[0].plot(t[sel], rec.true[sel, 0], 'k--', lw=1.0, label='true deck heave')
    ax[0].plot(t[sel], y_h[sel, 0], 'C0', lw=1.6, label='H-infinity filtered')
    ax[0].set_xlabel('t [s]')
    ax[0].set_ylabel('heave [m]')
    ax[0].set_title('Fig. 8: deck heave under Beaufort 4 with interference, raw vs filtered')
    ax[0].legend(loc='upper right', fontsize=8)
    k0 = int(round(warm / (t[1] - t[0])))
    fs = 1.0 / (t[1] - t[0])
    for x, lab, st in (
        (rec.measured[k0:, 0], 'raw', '0.6'),
        (y_h[k0:, 0], 'H-infinity', 'C0'),
        (rec.true[k0:, 0], 'true', 'k'),
    ):
        ff, p = welch(x, fs=fs, nperseg=min(4096, x.size))
        ax[1].semilogy(ff, np.sqrt(p), color=st, lw=1.0, label=lab)
    ax[1].set_xlim(0, 5)
    ax[1].set_xlabel('f [Hz]')
    ax[1].set_ylabel('amplitude spectrum [m/sqrt(Hz)]')
    ax[1].axvline(STOP_BAND_HZ, color='r', lw=0.8, ls=':')
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'fig8_deck_heave.png', dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    ax[0].loglog(f, np.abs(h_h), 'o-', label='H-infinity (measured)')
    ax[0].loglog(f, np.abs(h_b), 's-', label=f'Butterworth order {bw.order} (measured)')
    ax[0].axhline(STOP_BAND_GAIN, color='r', ls=':', lw=0.8)
    ax[0].axvline(STOP_BAND_HZ, color='r', ls=':', lw=0.8)
    ax[0].set_ylabel('gain')
    ax[0].legend(fontsize=8)
    ax[1].semilogx(f, [lag_deg(h) for h in h_h], 'o-')
    ax[1].semilogx(f, [lag_deg(h) for h in h_b], 's-')
    ax[1].set_ylabel('phase lag [deg] (wrapped)')
    ax[1].set_xlabel('f [Hz]')
    fig.tight_layout()
    fig.savefig(out / 'frequency_response.png', dpi=120)
    plt.close(fig)


def main(
    argv: list[str] | None = None,
    record: RecordSource | None = None,
    prog: str = 'python -m hinf_filter.report',
) -> int:
    """CLI: ``python -m hinf_filter.report --out DIR [--f0-hz F] [--form lines|weighted|paper]``.

    ``record`` as in :func:`make_report` (``wavecomp filter-report`` passes the simulator's).
    """
    form = {f.name: f for f in dataclasses.fields(HinfConfig)}['form']  # one source: HinfConfig
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split('\n')[0])
    ap.add_argument('--out', type=Path, default=Path('hinf_report'), help='output directory')
    ap.add_argument(
        '--f0-hz', type=float, default=None, help='design f0 (default: the HinfConfig default)'
    )
    ap.add_argument(
        '--form',
        choices=form.metadata['choices'],
        default=form.default,
        help=f'design form (default {form.default!r}, the HinfConfig default): {form.metadata["doc"]}',
    )
    ap.add_argument('--duration-s', type=float, default=600.0, help='length of the Fig. 8 record')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--quick', action='store_true', help='shorter sine sweeps')
    a = ap.parse_args(argv)
    kw: dict[str, object] = {'form': a.form}
    if a.f0_hz is not None:
        kw['omega0_rad_s'] = 2.0 * math.pi * a.f0_hz
    make_report(HinfConfig(**kw), a.out, a.duration_s, a.seed, a.quick, record)
    return 0


if __name__ == '__main__':
    sys.exit(main())
