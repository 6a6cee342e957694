"""Scoring of deck-motion forecasts: NRMSE per horizon, the result record, league table, JSON.

The one scoring module of the project, fed by two input adapters:

* offline, :mod:`wave_predictor.evaluate` (``wavecomp predict-eval``): a record (CSV, bag,
  synthetic) streamed through the predictor objects;
* ROS replay, ``wave_bringup.replay_predict`` (``wavecomp replay-predict``): a recorded run
  replayed into predictor nodes, their published Paths parsed.

Each adapter brings forecasts ``pred[i, j]`` made at origin ``t_i`` for ``t_i + h_j`` and the
truth record; this module does the rest, the same way for both:

* poses → ``[heave, roll, pitch]``: heave = position.z, roll and pitch the REP-103 angles of
  :func:`wavecomp_common.pose.rpy_from_quat`; a pose whose quaternion is not finite or is zero
  has nan roll and pitch (the nodes reject it);
* truth at ``t + h``: the not-a-knot cubic spline of the truth record (:func:`truth_at`); nan past
  its ends or inside a truth step longer than 1.5 nominal steps (a gap, e.g. the buoy's
  half-hour joins);
* ``NRMSE(h) = RMSE(h) / std(truth at the scored times)`` over the origins where forecast and
  truth are both finite (:func:`nrmse_per_horizon`); nan with fewer than 2, inf if the truth is
  constant.

Pure numpy/scipy: imports wavecomp_common, never wave_bringup.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline

from wavecomp_common.pose import DOF_NAMES, rpy_from_quat

#: a truth step longer than this many nominal steps is a gap: nothing is scored inside it
GAP_STEPS = 1.5


@dataclass(frozen=True)
class PredictorScore:
    """One predictor's scores on one input, and how it ran.

    ``nrmse[channel][j]`` is the NRMSE at ``horizons_s[j]`` (nan: not scored), ``rmse`` likewise
    (in the channel's unit), ``n_scored[j]`` the forecasts scored at that horizon (the most over
    the channels). An offline evaluation fills ``cost_us``, a ROS replay ``inputs`` to ``error``.
    """

    predictor: str
    horizons_s: tuple[float, ...]
    nrmse: Mapping[str, tuple[float, ...]]
    n_scored: tuple[int, ...] = ()
    rmse: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    cost_us: float = math.nan  # mean wall time per input sample (update + predict) [µs]
    inputs: int = 0  # messages published to the node
    answers: int = 0  # Paths received for them
    misses: int = 0  # inputs without an answer in time
    input_sha256: str = ''  # of the bytes published
    wall_s: float = 0.0
    error: str = ''  # why the predictor could not be scored ('' if it was)


def find_topic(topics: Iterable[str], name: str) -> str | None:
    """The first of ``topics`` that ends with ``name`` (leading and trailing '/' ignored)."""
    suffix = name.strip('/')
    return next((t for t in topics if t.rstrip('/').endswith(suffix)), None)


def hrp_of_poses(z: Any, quat_xyzw: Any) -> np.ndarray:
    """(n, 3) heave, roll, pitch of n poses from position z (n,) and quaternions (n, 4) x, y, z, w.

    Roll and pitch are nan where the quaternion is not finite or is zero.
    """
    z = np.asarray(z, dtype=float).reshape(-1)
    q = np.asarray(quat_xyzw, dtype=float).reshape(-1, 4)
    out = np.full((z.size, 3), np.nan)
    out[:, 0] = z
    ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 1e-9)
    if ok.any():
        out[ok, 1:] = np.array([rpy_from_quat(*row)[:2] for row in q[ok]])
    return out


def pose_series(msgs: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Header stamps [ns] (n,) int64 and (n, 3) heave, roll, pitch of PoseStamped messages.

    Any PoseStamped-like object works (rclpy, rosbags, mcap_ros2 messages).
    """
    t = np.array(
        [int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec) for m in msgs],
        dtype=np.int64,
    )
    q = [(o.x, o.y, o.z, o.w) for o in (m.pose.orientation for m in msgs)]
    return t, hrp_of_poses([m.pose.position.z for m in msgs], q)


def clean_series(t_ns: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples in stamp order [s], without repeated stamps and rows holding a non-finite value.

    Of samples sharing a stamp the first recorded one is kept (and dropped if not finite).
    """
    if t_ns.size == 0:
        return np.zeros(0), np.zeros((0,) + y.shape[1:])
    order = np.argsort(t_ns, kind='stable')
    t_ns, y = t_ns[order], y[order]
    keep = np.concatenate([[True], np.diff(t_ns) > 0]) & np.all(
        np.isfinite(y.reshape(y.shape[0], -1)), axis=1
    )
    return t_ns[keep] / 1e9, y[keep]


def truth_at(t_s: np.ndarray, y: np.ndarray, tq: Any) -> np.ndarray:
    """Truth ``y`` (n,) or (n, c) sampled at ``t_s`` (increasing), evaluated at times ``tq``.

    The not-a-knot cubic spline through the samples; nan outside ``[t_s[0], t_s[-1]]``, inside a
    step longer than :data:`GAP_STEPS` times the median step, or if there are fewer than 4
    samples. Returns ``tq.shape + y.shape[1:]``.
    """
    tq = np.asarray(tq, dtype=float)
    if t_s.size < 4:
        return np.full(tq.shape + y.shape[1:], np.nan)
    out = make_interp_spline(t_s, y, k=3)(np.clip(tq, t_s[0], t_s[-1]))
    j = np.clip(np.searchsorted(t_s, tq, side='right'), 1, t_s.size - 1)
    gap = (t_s[j] - t_s[j - 1]) > GAP_STEPS * float(np.median(np.diff(t_s)))
    out[(tq < t_s[0]) | (tq > t_s[-1]) | gap] = np.nan
    return out


def nrmse_per_horizon(
    pred: np.ndarray, truth: np.ndarray
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[int, ...]]:
    """NRMSE, RMSE and the number of scored forecasts per column of ``pred``, ``truth`` (n, k).

    Column j is scored over the rows where both are finite: ``RMSE = sqrt(mean(e²))``,
    ``NRMSE = RMSE / std(truth)`` (population std, inf if 0); fewer than 2 rows: nan, nan, 0.
    """
    ok = np.isfinite(pred) & np.isfinite(truth)
    rows = []
    for j in range(pred.shape[1]):
        m = ok[:, j]
        if m.sum() < 2:
            rows.append((math.nan, math.nan, 0))
            continue
        r = float(np.sqrt(np.mean((pred[m, j] - truth[m, j]) ** 2)))
        sd = float(np.std(truth[m, j]))
        rows.append((r / sd if sd > 0 else math.inf, r, int(m.sum())))
    nrmse, rmse, count = zip(*rows) if rows else ((), (), ())
    return tuple(nrmse), tuple(rmse), tuple(count)


def score_forecasts(
    predictor: str,
    horizons_s: Sequence[float],
    channels: Sequence[str],
    pred: np.ndarray,
    truth: np.ndarray,
    **run: Any,
) -> PredictorScore:
    """:class:`PredictorScore` of forecasts ``pred`` against ``truth``, both (n, k, len(channels)).

    ``run``: the other fields of the record (``cost_us``, ``inputs``, ...).
    """
    nrmse, rmse, counts = {}, {}, []
    for c, name in enumerate(channels):
        nrmse[name], rmse[name], n = nrmse_per_horizon(pred[:, :, c], truth[:, :, c])
        counts.append(n)
    n_scored = tuple(max(col) for col in zip(*counts)) if counts else ()
    hs = tuple(float(h) for h in horizons_s)
    return PredictorScore(predictor, hs, nrmse, n_scored, rmse, **run)


def horizon_key(h: float) -> str:
    """Text of a horizon [s] in tables and JSON keys: '0.25', '1', '2.5' (shortest exact)."""
    return f'{h:g}'


@dataclass(frozen=True)
class Column:
    """An extra league-table column: field ``attr`` of each :class:`PredictorScore`."""

    head: str
    attr: str
    width: int
    spec: str  # format spec of the value, e.g. '.1f', 'd'


def league_table(
    results: Sequence[PredictorScore],
    title: str = '',
    *,
    label: str = 'NRMSE {channel}',
    columns: Sequence[Column] = (),
    ranked: bool = False,
    footer: str = '',
) -> str:
    """Fixed-width NRMSE table, one block per channel of the first result.

    A block: the head (``label`` with the channel's name, the horizons, and in the first block
    the extra ``columns``), a rule, a row per predictor (best first at the first horizon if
    ``ranked``, nan last; a result's error follows its row in the first block). Blocks and the
    ``footer`` are separated by a blank line.
    """
    if not results:
        return ''
    hs = results[0].horizons_s
    width = max(12, *(len(r.predictor) for r in results))
    blocks = []
    for b, channel in enumerate(results[0].nrmse):
        extra = columns if b == 0 else ()
        head = (
            f'{label.format(channel=channel):<{width}}'
            + ''.join(f'{horizon_key(h) + " s":>9}' for h in hs)
            + ''.join(f'{c.head:>{c.width}}' for c in extra)
        )
        rows = list(results)
        if ranked:
            rows.sort(key=lambda r: (math.isnan(r.nrmse[channel][0]), r.nrmse[channel][0]))
        lines = [head, '-' * len(head)]
        for r in rows:
            row = (
                f'{r.predictor:<{width}}'
                + ''.join(f'{v:9.3f}' for v in r.nrmse[channel])
                + ''.join(f'{getattr(r, c.attr):{c.width}{c.spec}}' for c in extra)
            )
            lines.append(row + (f'  error: {r.error}' if b == 0 and r.error else ''))
        blocks.append('\n'.join(lines))
    body = '\n\n'.join(blocks + ([footer] if footer else []))
    return f'{title}\n{body}' if title else body


def json_value(v: float) -> float | None:
    """A score in JSON: rounded to 6 decimals; null if not finite (nan: not scored)."""
    return round(v, 6) if math.isfinite(v) else None


def write_json(path: str | Path, doc: Any) -> Path:
    """Write ``doc`` as indented JSON (creating the folder); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + '\n')
    return path


__all__ = [
    'DOF_NAMES',
    'GAP_STEPS',
    'Column',
    'PredictorScore',
    'clean_series',
    'find_topic',
    'horizon_key',
    'hrp_of_poses',
    'json_value',
    'league_table',
    'nrmse_per_horizon',
    'pose_series',
    'score_forecasts',
    'truth_at',
    'write_json',
]
