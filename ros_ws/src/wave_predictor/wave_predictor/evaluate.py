"""Offline, causal evaluation of predictors on records: the offline input of the scoring.

Protocol (the same predictor objects as the nodes, no ROS; the scores, table and JSON are
:mod:`wave_predictor.scoring`'s):

* The record's input is streamed sample by sample through :meth:`Predictor.update`; after each
  sample of the scored part (after the first ``warmup_fraction`` of the samples) the predictor is
  asked for every horizon. Nothing from the future enters a forecast. ``ls_ar_ref`` is fitted
  once on the warm-up part (the issue's "first half"), then frozen.
* Truth at ``t_i + h``: ``protocol='interp'`` (default) evaluates the not-a-knot cubic spline of
  the truth record at ``t_i + h`` (arbitrary horizons, any rate; :func:`scoring.truth_at`);
  scores whose ``t_i + h`` falls in a truth step longer than 1.5 nominal samples (the buoy's
  half-hour joins), or past the end, are skipped. ``protocol='steps'`` rounds each horizon to
  ``k = max(1, round(h/dt))`` whole samples and compares with the sample ``i + k`` itself
  (records whose input is the truth, with regular steps only): the protocol of the issue's
  AR(30 s) reference numbers.
* ``NRMSE(h) = RMSE(h) / std(truth at the scored times)``.
* Irregular input steps (the buoy's 0.78-2.34 s joins) are streamed as they are: the predictors
  bridge a missing sample (see :class:`wave_predictor.base.Predictor`); ``resample_hz`` instead
  resamples the input to a uniform rate first (linear interpolation; an offline convenience that
  uses the next sample, so not strictly causal by up to one sample).

Records: CSV (``t_s`` + named columns, e.g. the buoy's ``t_s,heave_m``), an MCAP rosbag2 of this
project (input /deck/pose_filtered, truth /deck/pose_true, columns heave/roll/pitch), or a seeded
synthetic deck-motion record of a deck model passed in (:data:`DeckModelFactory`; ``wavecomp
predict-eval`` passes the simulator's DeckMotionModel, vessel mode).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from tqdm import tqdm

from wave_predictor.base import Predictor, PredictorError
from wave_predictor.registry import make_predictor, predictor_spec
from wave_predictor.scoring import (
    DOF_NAMES,
    Column,
    PredictorScore,
    clean_series,
    find_topic,
    horizon_key,
    json_value,
    nrmse_per_horizon,
    pose_series,
    truth_at,
)
from wave_predictor.scoring import league_table as _league_table

DEFAULT_HORIZONS_S = (0.25, 0.5, 1.0, 2.0, 3.0, 5.0)
HRP_NAMES = DOF_NAMES
#: the extra column of the predict-eval table
COST_COLUMN = Column('us/smp', 'cost_us', 9, '.1f')

# Input limits, checked before anything is allocated. The predictors size their windows in
# samples (window_s / dt): a 1e-12 s step asked ar for a 684 TiB ring buffer.
#: protocol 'steps': sample i + k is the target of horizon k·dt when it lies within this many
#: steps of t_i + k·dt (a missing sample in between moves it by a whole one)
STEPS_TOLERANCE = 0.5

#: allowed nominal (median) time step of a record [s]: 1 kHz to one sample per 10 min
DT_RANGE_S = (1e-3, 600.0)
#: at most this many samples in a generated (synthetic or resampled) record
MAX_SAMPLES = 20_000_000
#: horizons allowed [s]: (0, MAX_HORIZON_S]
MAX_HORIZON_S = 3600.0
#: largest |value| allowed in a CSV data column (larger ones overflow the predictors' maths:
#: squares of 1e155 are inf) and in its t_s column [s]
MAX_ABS_VALUE = 1e6
MAX_ABS_TIME_S = 1e12


class EvalError(ValueError):
    """A record cannot be read or an evaluation request is invalid."""


@dataclasses.dataclass(frozen=True)
class Record:
    """A record to evaluate on.

    Attributes:
        t_s: (n,) input sample times [s], strictly increasing.
        y: (n, m) input samples (what the predictor sees).
        names: (m,) column names.
        truth_t_s: (n_t,) truth times [s]; truth_y: (n_t, m) truth (== input for CSV records).
        source: description; model: the deck model of a synthetic record (for the oracle), else None.
    """

    t_s: np.ndarray
    y: np.ndarray
    names: tuple[str, ...]
    truth_t_s: np.ndarray
    truth_y: np.ndarray
    source: str
    model: Any = None

    @property
    def sample_dt_s(self) -> float:
        """Nominal (median) input period [s]."""
        return float(np.median(np.diff(self.t_s)))

    def column(self, name: str | None) -> int:
        """Index of a column by name ('heave' matches 'heave_m'); None = the first."""
        if name is None:
            return 0
        for i, n in enumerate(self.names):
            if n == name or n.split('_')[0] == name:
                return i
        msg = f'column {name!r} not in the record; columns: {", ".join(self.names)}'
        raise EvalError(msg)


def check_time_step(dt: float, what: str) -> None:
    """Refuse a nominal time step outside :data:`DT_RANGE_S` (``what`` names the field)."""
    lo, hi = DT_RANGE_S
    if not lo <= dt <= hi:
        msg = f'{what}: {dt:.6g} s is out of range; allowed [{lo:g}, {hi:g}] s'
        raise EvalError(msg)


def _check_samples(n: float, what: str) -> None:
    if not n <= MAX_SAMPLES:
        msg = f'{what}: {n:.6g} samples is too many; allowed at most {MAX_SAMPLES}'
        raise EvalError(msg)


def _line_of_row(path: Path, row: int) -> int:
    """1-based file line of data row ``row`` of a CSV read by ``np.loadtxt(skiprows=1)`` (which
    skips blank and ``#`` comment lines)."""
    with path.open(newline='') as fh:
        next(fh, None)
        k = -1
        for lineno, line in enumerate(fh, start=2):
            if line.split('#', 1)[0].strip():
                k += 1
                if k == row:
                    return lineno
    return row + 2


def _check_times(t: np.ndarray, what: str) -> None:
    if t.size < 4:
        msg = f'{what}: need at least 4 samples, got {t.size}'
        raise EvalError(msg)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        msg = f'{what}: times must be finite and strictly increasing'
        raise EvalError(msg)


def load_csv(path: str | Path) -> Record:
    """CSV with a header: ``t_s`` plus one or more numeric columns (truth = input)."""
    path = Path(path)
    try:
        with path.open(newline='', encoding='utf-8-sig') as fh:  # a BOM is not part of t_s
            header = next(csv.reader(fh))
        data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    except (OSError, StopIteration, ValueError) as exc:
        msg = f'cannot read CSV {path}: {exc}'
        raise EvalError(msg) from None
    header = [h.strip() for h in header]
    if 't_s' not in header or len(header) < 2 or data.shape[1] != len(header):
        msg = f'{path}: expected a header with t_s and at least one data column, got {header}'
        raise EvalError(msg)
    ti = header.index('t_s')
    cols = [i for i in range(len(header)) if i != ti]
    for j, name in enumerate(header):
        limit = MAX_ABS_TIME_S if j == ti else MAX_ABS_VALUE
        bad = ~(np.abs(data[:, j]) <= limit)  # also nan
        if bad.any():
            i = int(np.argmax(bad))
            msg = (
                f'{path} line {_line_of_row(path, i)}, column {name}: {float(data[i, j])!r} is out of '
                f'range; allowed |value| <= {limit:g}'
            )
            raise EvalError(msg)
    t = data[:, ti]
    y = data[:, cols]
    _check_times(t, str(path))
    check_time_step(float(np.median(np.diff(t))), f'{path}: time step (median t_s step)')
    names = tuple(header[i] for i in cols)
    return Record(t, y, names, t, y, f'csv:{path}')


def load_bag(
    path: str | Path, input_topic: str = 'deck/pose_filtered', truth_topic: str = 'deck/pose_true'
) -> Record:
    """A rosbag2 (MCAP) of this project: input and truth poses → heave/roll/pitch records.

    ``path`` is the bag directory (with metadata.yaml) or its ``.mcap`` file. Message stamps
    (header.stamp, sim time) are the sample times; duplicate/out-of-order stamps and unusable
    poses (non-finite, zero quaternion) are dropped (as the node would reject them).
    """
    path = Path(path)
    bagdir = path if path.is_dir() else path.parent
    msgs: dict[str, list[Any]] = {input_topic: [], truth_topic: []}
    try:
        if (bagdir / 'metadata.yaml').exists():
            with AnyReader([bagdir]) as reader:
                names = {c.topic for c in reader.connections}
                found = {k: find_topic(names, k) for k in msgs}
                if found[input_topic] is None:
                    msg = f'{path}: no topic {input_topic} (topics: {", ".join(sorted(names))})'
                    raise EvalError(msg)
                conns = [c for c in reader.connections if c.topic in found.values()]
                for conn, _ts, raw in reader.messages(connections=conns):
                    key = input_topic if conn.topic == found[input_topic] else truth_topic
                    msgs[key].append(reader.deserialize(raw, conn.msgtype))
        else:
            for m in read_ros2_messages(str(path)):
                for key in msgs:
                    if find_topic((m.channel.topic,), key):
                        msgs[key].append(m.ros_msg)
    except EvalError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad bag
        msg = f'cannot read bag {path}: {exc}'
        raise EvalError(msg) from None
    t, y = clean_series(*pose_series(msgs[input_topic]))
    _check_times(t, f'{path} {input_topic}')
    if msgs[truth_topic]:
        tt, yt = clean_series(*pose_series(msgs[truth_topic]))
    else:
        tt, yt = t, y
    return Record(t, y, HRP_NAMES, tt, yt, f'bag:{path}')


#: (sea preset, seed, ship mode) -> a deck model whose ``motion(t)`` gives (n, 3) [heave_m,
#: roll_rad, pitch_rad] for an (n,) time array: what a synthetic record is made of (the simulator's
#: DeckMotionModel when ``wavecomp predict-eval`` passes wave_bringup.offline.deck_model)
DeckModelFactory = Callable[[str, int, str], Any]

#: why a synthetic record cannot be made without a deck model
NO_DECK_MODEL = (
    "--synthetic needs the simulator's sea and ship model: run it as `wavecomp predict-eval "
    "--synthetic ...` (wave_bringup gives it wave_sim's), or pass deck_model= to load_input"
)


def synthetic_record(
    deck_model: DeckModelFactory | None,
    preset: str = 'beaufort_4',
    duration_s: float = 1800.0,
    rate_hz: float = 50.0,
    seed: int = 1,
    noise_rel: float = 0.0,
    ship_mode: str = 'vessel',
) -> Record:
    """Seeded deck motion of ``deck_model(preset, seed, ship_mode)`` sampled at ``rate_hz``.

    ``noise_rel``: white sensor noise with std = noise_rel × each channel's std (0.1 ≈ SNR 20 dB),
    seeded with ``seed + 1``; the truth is the noise-free motion. The record keeps the model
    (``Record.model``): a predictor that reads it (``PredictorSpec.needs_model``, the oracle) can
    be scored on it.
    """
    if deck_model is None:
        raise EvalError(NO_DECK_MODEL)
    if not rate_hz > 0.0:
        raise EvalError(f'rate_hz: {rate_hz:g} Hz is out of range; must be > 0')
    check_time_step(1.0 / rate_hz, f'rate_hz {rate_hz:g} Hz: time step')
    if not 0.0 < duration_s < np.inf:
        raise EvalError(f'duration_s: {duration_s:g} s is out of range; must be > 0 and finite')
    _check_samples(
        duration_s * rate_hz, f'duration_s x rate_hz ({duration_s:g} s x {rate_hz:g} Hz)'
    )
    model = deck_model(preset, int(seed), ship_mode)
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    truth = np.asarray(model.motion(t), dtype=float).reshape(n, 3)
    y = truth
    if noise_rel > 0.0:
        rng = np.random.default_rng(seed + 1)
        y = truth + rng.normal(size=truth.shape) * (noise_rel * truth.std(axis=0))
    return Record(
        t,
        y,
        HRP_NAMES,
        t,
        truth,
        f'synthetic:{preset}/{ship_mode}/seed{seed}/{rate_hz:g}Hz/{duration_s:g}s/noise{noise_rel:g}',
        model=model,
    )


def resample(record: Record, rate_hz: float) -> Record:
    """Input linearly resampled to a uniform ``rate_hz`` (truth unchanged)."""
    if not rate_hz > 0.0:
        raise EvalError(f'resample_hz: {rate_hz:g} Hz is out of range; must be > 0')
    check_time_step(1.0 / rate_hz, f'resample_hz {rate_hz:g} Hz: time step')
    span = float(record.t_s[-1] - record.t_s[0])
    _check_samples(span * rate_hz, f'resample_hz {rate_hz:g} Hz over {span:g} s')
    t = np.arange(record.t_s[0], record.t_s[-1] + 1e-9, 1.0 / rate_hz)
    y = np.stack(
        [np.interp(t, record.t_s, record.y[:, j]) for j in range(record.y.shape[1])], axis=1
    )
    return dataclasses.replace(
        record, t_s=t, y=y, source=record.source + f'/resampled{rate_hz:g}Hz'
    )


def join_artefacts(record: Record, max_fraction: float = 0.01) -> bool:
    """True if the record's irregular steps look like file-join artefacts, not real gaps.

    I.e. every step is within 1 % of an integer multiple (1-3) of the median and fewer than
    ``max_fraction`` of the steps are not 1x — the buoy record's half-hour joins, whose "missing"
    1-2 samples sit somewhere inside the file (README) while the data is contiguous.
    """
    d = np.diff(record.t_s)
    dt = float(np.median(d))
    ratio = d / dt
    mult = np.round(ratio)
    regular = np.abs(ratio - 1.0) < 0.01
    return bool(
        np.all(np.abs(ratio - mult) < 0.01)
        and np.all(mult <= 3)
        and 0 < np.count_nonzero(~regular) < max_fraction * d.size
    )


def retime(record: Record) -> Record:
    """Treat the samples as a contiguous uniform stream: ``t_i = t_0 + i·median(dt)`` (truth too).

    Only for records whose input is the truth (CSV); see :func:`join_artefacts`.
    """
    dt = record.sample_dt_s
    t = record.t_s[0] + np.arange(record.t_s.size) * dt
    same = np.array_equal(record.truth_t_s, record.t_s)
    if not same:
        raise EvalError('retime: only for records whose truth is the input itself (CSV)')
    return dataclasses.replace(record, t_s=t, truth_t_s=t, source=record.source + '/retimed')


def truncate(record: Record, max_samples: int) -> Record:
    """The first ``max_samples`` input samples (a separate truth record keeps 30 s more, so the
    last forecasts can still be scored)."""
    if max_samples <= 0 or max_samples >= record.t_s.size:
        return record
    t = record.t_s[:max_samples]
    if np.array_equal(record.truth_t_s, record.t_s):  # truth is the input (CSV): same cut
        return dataclasses.replace(
            record,
            t_s=t,
            y=record.y[:max_samples],
            truth_t_s=t,
            truth_y=record.truth_y[:max_samples],
        )
    keep = record.truth_t_s <= t[-1] + 10.0 * record.sample_dt_s + 30.0
    return dataclasses.replace(
        record,
        t_s=t,
        y=record.y[:max_samples],
        truth_t_s=record.truth_t_s[keep],
        truth_y=record.truth_y[keep],
    )


@dataclasses.dataclass(frozen=True)
class EvalResult:
    """One predictor on one record column: its :class:`PredictorScore` (one channel, the
    column) and the scored traces, with the score by horizon (``nrmse[h]``)."""

    score: PredictorScore
    trace_t_s: np.ndarray  # scored origin times (for plots)
    trace_pred: np.ndarray  # (n_scored_all, k) forecasts
    trace_truth: np.ndarray  # (n_scored_all, k) truth (nan where unscored)
    #: wall time [s] in the predictor (building or fitting it, every update and predict) and
    #: the whole evaluate() call; the difference is the scorer's own overhead
    predictor_s: float = math.nan
    total_s: float = math.nan

    @property
    def predictor(self) -> str:
        return self.score.predictor

    @property
    def horizons_s(self) -> tuple[float, ...]:
        return self.score.horizons_s

    @property
    def cost_us(self) -> float:
        """Mean wall time per sample in the predictor's update and predict [µs]."""
        return self.score.cost_us

    @property
    def nrmse(self) -> dict[float, float]:
        return self._by_horizon(next(iter(self.score.nrmse.values())))

    @property
    def rmse(self) -> dict[float, float]:
        return self._by_horizon(next(iter(self.score.rmse.values())))

    @property
    def n_scored(self) -> dict[float, int]:
        return self._by_horizon(self.score.n_scored)

    def _by_horizon(self, values: Sequence[Any]) -> dict[float, Any]:
        return dict(zip(self.horizons_s, values))


def _build(
    name: str, record: Record, col: int, n_warm: int, dt: float, overrides: dict[str, Any]
) -> Predictor:
    spec = predictor_spec(name)
    if spec.needs_model:  # reads the record's own deck model (the oracle)
        if record.model is None:
            msg = f'{name} needs the deck model: only synthetic records can be scored against it'
            raise EvalError(msg)
        return make_predictor(
            name, dt, model=record.model, channels=(col,), **{'input_delay_s': 0.0, **overrides}
        )
    if spec.needs_training:  # fitted on the warm-up part (ls_ar_ref)
        if n_warm < 16:
            raise EvalError(f'{name} needs a warm-up part to fit on (warmup_fraction > 0)')
        return make_predictor(name, dt, training=record.y[:n_warm, col : col + 1], **overrides)
    return make_predictor(name, dt, **overrides)


def evaluate(
    record: Record,
    predictor: str,
    horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
    column: str | None = None,
    warmup_fraction: float = 0.5,
    protocol: str = 'interp',
    overrides: dict[str, Any] | None = None,
    gap_reset_s: float = np.inf,
    progress: bool = False,
) -> EvalResult:
    """Stream one column of ``record`` through ``predictor`` and score NRMSE per horizon.

    Args:
        horizons_s: (k,) horizons [s], each > 0.
        column: column name (None = first); warmup_fraction: unscored leading fraction [0, 1).
        protocol: 'interp' or 'steps' (see module doc).
        overrides: config field overrides of the predictor.
        gap_reset_s: input steps longer than this reset the predictor (as the node does).
    """
    hs = np.asarray(horizons_s, dtype=float)
    if hs.ndim != 1 or hs.size == 0 or np.any(hs <= 0.0) or not np.all(np.isfinite(hs)):
        raise EvalError(f'horizons must be positive and finite, got {list(horizons_s)}')
    if np.any(hs > MAX_HORIZON_S):
        msg = f'horizons: {float(hs.max()):g} s is out of range; allowed (0, {MAX_HORIZON_S:g}] s'
        raise EvalError(msg)
    if not 0.0 <= warmup_fraction < 1.0:
        raise EvalError(f'warmup_fraction must be in [0, 1), got {warmup_fraction}')
    if protocol not in ('interp', 'steps'):
        raise EvalError(f"protocol must be 'interp' or 'steps', got {protocol!r}")
    col = record.column(column)
    n = record.t_s.size
    n_warm = int(np.floor(warmup_fraction * n))
    dt = record.sample_dt_s
    check_time_step(dt, f'{record.source}: time step (median input step)')
    t_call = time.perf_counter()
    pred = _build(predictor, record, col, n_warm, dt, dict(overrides or {}))
    in_predictor = time.perf_counter() - t_call  # building it (a fit on the warm-up included)
    t, y = record.t_s, record.y[:, col]
    if protocol == 'steps':
        if not (
            np.array_equal(record.truth_t_s, record.t_s)
            and np.array_equal(record.truth_y, record.y)
        ):
            raise EvalError("protocol 'steps' needs a record whose input is its truth (CSV)")
        steps = np.maximum(1, np.round(hs / dt)).astype(int)
        h_eval = steps * dt
    else:
        h_eval = hs
    n_sc = n - n_warm
    preds = np.full((n_sc, hs.size), np.nan)
    it: Iterable[int] = range(n)
    if progress:
        it = tqdm(it, total=n, desc=f'{predictor:>12s}', unit='smp', mininterval=0.5, leave=False)
    sample = np.empty(1)
    clock = time.perf_counter
    per_sample = 0.0  # update (and predict) only: the scorer's own loop work is not counted
    for i in it:
        if i and t[i] - t[i - 1] > gap_reset_s:
            pred.reset()
        sample[0] = y[i]
        c0 = clock()
        pred.update(t[i], sample)
        if i >= n_warm:
            out = pred.predict(h_eval)
            per_sample += clock() - c0
            preds[i - n_warm] = out[:, 0]
        else:
            per_sample += clock() - c0
    cost_us = per_sample / n * 1e6
    in_predictor += per_sample
    ts = t[n_warm:]
    if not np.all(np.isfinite(preds)):  # the maths overflowed: refuse, never a nan table
        i = int(np.argmax(~np.all(np.isfinite(preds), axis=1)))
        msg = (
            f'{predictor}: non-finite forecast at t = {ts[i]:.6g} s of column '
            f'{record.names[col]} ({record.source}): the values overflow its arithmetic'
        )
        raise EvalError(msg)
    if protocol == 'steps':
        truth = np.full_like(preds, np.nan)
        idx = np.arange(n_warm, n)
        for j, k in enumerate(steps):
            ok = idx + k < n
            jj = idx[ok] + k
            # sample i + k is the target when it lies k steps on within half a step: stamps
            # rounded to a coarse resolution drift from k·median(dt) by up to k times the
            # rounding (0.1 ms stamps of a 20.005 Hz record: 0.75 ms at 3 s, over the old
            # 1 %-of-dt bound at every horizon from 2 s on: a silent NaN), while a missing
            # sample in between moves the target by a whole step
            regular = np.abs((t[jj] - t[idx[ok]]) - k * dt) < STEPS_TOLERANCE * dt
            col_truth = np.full(idx.size, np.nan)
            col_truth[np.flatnonzero(ok)[regular]] = y[jj[regular]]
            truth[:, j] = col_truth
    else:
        truth = truth_at(record.truth_t_s, record.truth_y[:, col], ts[:, None] + hs[None, :])
    nrmse, rmse, count = nrmse_per_horizon(preds, truth)
    if not any(count):
        span = float(t[-1] - t[n_warm]) if n_warm < n else 0.0
        msg = (
            f'{record.source}: no forecast could be scored at any horizon (the scored part is '
            f'{span:.6g} s long; horizons {", ".join(f"{h:g}" for h in hs)} s)'
        )
        raise EvalError(msg)
    name = record.names[col]
    score = PredictorScore(
        predictor,
        tuple(float(h) for h in hs),
        {name: nrmse},
        count,
        {name: rmse},
        cost_us=cost_us,
    )
    return EvalResult(score, ts, preds, truth, in_predictor, time.perf_counter() - t_call)


def results_json(results: Sequence[EvalResult]) -> dict[str, dict[str, float | None]]:
    """``{"<predictor>": {"<horizon_s>": nrmse}}`` (null: not scored)."""
    return {
        r.predictor: {horizon_key(h): json_value(v) for h, v in r.nrmse.items()} for r in results
    }


def league_table(results: Sequence[EvalResult], title: str = '') -> str:
    """Fixed-width table: rows predictors in the given order, columns horizons (NRMSE), µs/sample."""
    scores = [r.score for r in results]
    return _league_table(scores, title, label='predictor', columns=(COST_COLUMN,))


def plot_results(
    results: Sequence[EvalResult],
    path: str | Path,
    title: str = '',
    horizon_s: float | None = None,
    span_s: float = 120.0,
) -> Path:
    """Predicted vs actual at one horizon (first ``span_s`` of the scored part) + NRMSE vs horizon."""
    import matplotlib  # lazy: matplotlib only when plotting

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    hs = np.array(results[0].horizons_s)
    h = float(horizon_s) if horizon_s is not None else float(hs[np.argmin(np.abs(hs - 1.0))])
    j = int(np.argmin(np.abs(hs - h)))
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7.5))
    r0 = results[0]
    sel = r0.trace_t_s - r0.trace_t_s[0] <= span_s
    tq = r0.trace_t_s[sel] + hs[j]
    ax1.plot(tq, r0.trace_truth[sel, j], 'k-', lw=1.6, label='actual')
    for r in results:
        ax1.plot(tq, r.trace_pred[sel, j], lw=1.0, label=f'{r.predictor} ({hs[j]:g} s ahead)')
    ax1.set_xlabel('time of the predicted sample [s]')
    ax1.set_ylabel('signal')
    ax1.set_title(f'{title} — forecast {hs[j]:g} s ahead vs actual'.strip(' —'))
    ax1.legend(loc='upper right', fontsize=8)
    ax1.grid(alpha=0.3)
    for r in results:
        ax2.plot(hs, [r.nrmse[x] for x in r.horizons_s], 'o-', label=r.predictor)
    ax2.set_xlabel('horizon [s]')
    ax2.set_ylabel('NRMSE = RMSE / std')
    ax2.set_title('error vs horizon (scored part)')
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_input(
    spec: str,
    *,
    synthetic: str | None = None,
    duration_s: float = 1800.0,
    rate_hz: float = 50.0,
    seed: int = 1,
    noise_rel: float = 0.0,
    deck_model: DeckModelFactory | None = None,
) -> Record:
    """A record from a CSV path, a bag (directory or .mcap) or a synthetic preset name (made of
    ``deck_model``: :func:`synthetic_record`)."""
    if synthetic:
        return synthetic_record(deck_model, synthetic, duration_s, rate_hz, seed, noise_rel)
    p = Path(spec)
    if not p.exists():
        raise EvalError(f'input {spec} does not exist')
    if p.is_dir() or p.suffix == '.mcap':
        return load_bag(p)
    return load_csv(p)


__all__ = [
    'DEFAULT_HORIZONS_S',
    'DT_RANGE_S',
    'MAX_ABS_VALUE',
    'MAX_HORIZON_S',
    'MAX_SAMPLES',
    'EvalError',
    'EvalResult',
    'PredictorError',
    'Record',
    'check_time_step',
    'evaluate',
    'join_artefacts',
    'league_table',
    'load_bag',
    'load_csv',
    'load_input',
    'plot_results',
    'resample',
    'results_json',
    'retime',
    'synthetic_record',
    'truncate',
]
