"""Predictor swap on a recording: one recorded run replayed into several predictor nodes.

``wavecomp replay-predict BAG --predictors fft_kalman,ar,persistence [--horizons 0.25 0.5 1 2]
[--warmup-fraction F] [--param name:=value ...] [--mode auto|inprocess|subprocess] [--json FILE]``

For each predictor in turn, on a private ROS domain:

1. the predictor node is started (in-process from :mod:`wave_predictor.nodes` when it can be,
   else its executable ``<name>_node``), with ``use_sim_time`` and the run's parameters (see
   :func:`run_params`; ``--param`` overrides);
2. the recorded /deck/pose_filtered messages are published as their recorded bytes, in
   lockstep like the simulator: /clock = the input stamp, the recorded /deck/pose_true of that
   tick (for predictors that read it: the oracle), then the input, then wait for the
   /deck/pose_predicted Path stamped with it (a missing answer within ``--timeout`` is a miss);
3. the forecasts ``poses[i]`` (stamped ``t + i·dt``) at each horizon are scored against the
   recorded /deck/pose_true (its cubic spline at ``t + h``, nothing inside a gap) after the first
   ``warmup_fraction`` of the inputs: ``NRMSE(h) = RMSE / std(truth)`` per heave, roll, pitch
   (:mod:`wave_predictor.scoring`, as ``wavecomp predict-eval``).

Every predictor gets byte-identical input: the SHA-256 of the bytes actually published is
recorded per predictor and checked to equal the bag's; the league table prints it.

This module is the ROS replay input of the scoring: the bag is read with :mod:`wave_bringup.bag`,
the scores, table and JSON are :mod:`wave_predictor.scoring`'s.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import math
import os
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.msgdefs import message_class
from wave_bringup.bag.reader import bag_info, read_messages
from wave_bringup.bag.records import BagMessage
from wave_bringup.bag.replay import SETTLE_S
from wave_bringup.config import parse_yaml, yaml_problem
from wave_predictor.registry import PredictorSettings
from wave_predictor.scoring import (
    DOF_NAMES,
    Column,
    PredictorScore,
    clean_series,
    find_topic,
    hrp_of_poses,
    json_value,
    pose_series,
    score_forecasts,
    truth_at,
    write_json,
)
from wave_predictor.scoring import league_table as _league_table
from wavecomp_common.contract import CLOCK_QOS, DATA_QOS
from wavecomp_common.domain import lease_domain
from wavecomp_common.spin import spin_for, spin_until
from wavecomp_common.time_utils import ns_to_stamp

INPUT_TOPIC = '/deck/pose_filtered'
TRUTH_TOPIC = '/deck/pose_true'
OUTPUT_TOPIC = '/deck/pose_predicted'
DOFS = DOF_NAMES
DEFAULT_HORIZONS_S = (0.25, 0.5, 1.0, 2.0)
COMMON_PARAMS = ('horizon_s', 'path_dt_s', 'sample_dt_s', 'gap_reset_s')
#: the extra columns of the league table (first block)
RUN_COLUMNS = (
    Column('answers', 'answers', 9, 'd'),
    Column('misses', 'misses', 8, 'd'),
    Column('wall s', 'wall_s', 8, '.1f'),
)
#: longest wait of one spin while waiting in the lockstep loop [s]
SPIN_PERIOD_S = 0.005

#: ``factory(context, parameter_overrides) -> Node`` building one predictor node in-process.
NodeFactory = Callable[[Any, list[Any]], Any]


@dataclass(frozen=True)
class ReplayInput:
    """What is replayed into every predictor, and the truth it is scored against."""

    messages: tuple[BagMessage, ...]  # the input topic, log-time order
    stamps_ns: np.ndarray  # (n,) header stamps of the inputs
    sha256: str  # of the concatenated input bytes
    truth_t_s: np.ndarray  # (n_t,) truth stamps [s], increasing
    truth_hrp: np.ndarray  # (n_t, 3) heave [m], roll, pitch [rad]
    truth_messages: tuple[BagMessage, ...] = ()  # /deck/pose_true as recorded (replayed too)
    run_predictor: str = ''  # the predictor of the recorded run (custom_data)


def load_input(bag: str | os.PathLike[str]) -> ReplayInput:
    """The input (/deck/pose_filtered bytes) and truth (/deck/pose_true) of a recorded run."""
    info = bag_info(bag)
    names = [t.name for t in info.topics]
    topic_in, topic_truth = find_topic(names, INPUT_TOPIC), find_topic(names, TRUTH_TOPIC)
    if topic_in is None or topic_truth is None:
        msg = f'{bag}: needs {INPUT_TOPIC} and {TRUTH_TOPIC}; it has {sorted(names)}'
        raise BagError(msg)
    inputs, truth = [], []
    for m in read_messages(bag, topics=[topic_in, topic_truth]):
        (inputs if m.topic == topic_in else truth).append(m)
    if not inputs:
        msg = f'{bag}: no {INPUT_TOPIC} messages'
        raise BagError(msg)
    stamps, _ = pose_series([deserialize_message(m.data, PoseStamped) for m in inputs])
    tt, hrp = clean_series(*pose_series([deserialize_message(m.data, PoseStamped) for m in truth]))
    digest = hashlib.sha256(b''.join(m.data for m in inputs)).hexdigest()
    return ReplayInput(
        tuple(inputs),
        stamps,
        digest,
        tt,
        hrp,
        tuple(truth),
        info.custom_data.get('predictor', ''),
    )


def recorded_params(bag: str | os.PathLike[str]) -> dict[str, Any]:
    """The ROS parameters the run's predictor ran with (``params/predictor.yaml`` beside the
    bag), or {} without the file."""
    directory = Path(bag) if Path(bag).is_dir() else Path(bag).parent
    path = directory / 'params' / 'predictor.yaml'
    if not path.is_file():
        return {}
    params: dict[str, Any] = {}
    doc = yaml.safe_load(path.read_text()) or {}
    for section in doc.values():  # {node_name: {ros__parameters: {...}}}
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            params.update(section['ros__parameters'])
    return params


def run_params(
    bag: str | os.PathLike[str],
    data: ReplayInput,
    predictor: str = '',
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Parameters of a replayed predictor node, from the run's ``params/predictor.yaml``.

    The run's own predictor (``custom_data['predictor']``) gets all of its parameters back (so
    the replay reproduces the run's forecasts; the oracle gets its sea, ship and seed); any other
    predictor gets the common ones (``horizon_s``, ``path_dt_s``, ``sample_dt_s``,
    ``gap_reset_s``) and its own defaults. Without the file, ``sample_dt_s`` is the median input
    step. ``overrides`` come last.
    """
    keep_all = bool(predictor) and predictor == data.run_predictor
    params = {
        k: v
        for k, v in recorded_params(bag).items()
        if (keep_all or k in COMMON_PARAMS) and k != 'use_sim_time'
    }
    if 'sample_dt_s' not in params and data.stamps_ns.size > 1:
        params['sample_dt_s'] = float(np.median(np.diff(data.stamps_ns))) / 1e9
    params.update(overrides or {})
    return params


def inprocess_factory(name: str) -> NodeFactory | None:
    """In-process constructor of predictor ``name`` from :mod:`wave_predictor.nodes` (or None)."""
    try:  # optional: the nodes need rclpy and the predictors' packages installed
        mod = importlib.import_module('wave_predictor.nodes')
    except ImportError:
        return None
    node_class_for = getattr(mod, 'node_class_for', None)
    if callable(node_class_for):
        cls = node_class_for(name)
        return lambda ctx, overrides: cls(context=ctx, parameter_overrides=overrides)
    cls = getattr(mod, 'PredictorNode', None)
    if cls is None:
        return None
    return lambda ctx, overrides: cls(name, context=ctx, parameter_overrides=overrides)


def _executable(name: str) -> Path:
    exe = Path(sys.prefix) / 'bin' / f'{name}_node'
    if not exe.exists():
        msg = f'no predictor executable {exe}'
        raise BagError(msg)
    return exe


def _subscriptions_matched(node: Any) -> bool:
    """True once every subscription of ``node`` on a replayed topic has matched its publisher."""
    subs = [s for s in node.subscriptions if s.topic_name in (INPUT_TOPIC, TRUTH_TOPIC)]
    return bool(subs) and all(s.get_publisher_count() > 0 for s in subs)


def run_predictor(
    data: ReplayInput,
    name: str,
    params: Mapping[str, Any],
    *,
    factory: NodeFactory | None = None,
    mode: str = 'auto',
    timeout_s: float = 2.0,
    max_misses: int = 20,
) -> tuple[list[tuple[int, bytes]], PredictorScore]:
    """Replay ``data`` into predictor ``name`` in lockstep; returns its Paths and a bare score.

    Returns:
        ``[(input_stamp_ns, serialized Path)]`` in input order and a :class:`PredictorScore`
        without NRMSE.
    """
    if mode not in ('auto', 'inprocess', 'subprocess'):
        msg = f"mode must be 'auto', 'inprocess' or 'subprocess', got {mode!r}"
        raise BagError(msg)
    if factory is None and mode != 'subprocess':
        factory = inprocess_factory(name)
        if factory is None and mode == 'inprocess':
            msg = f'predictor {name!r} cannot be built in-process (no wave_predictor.nodes)'
            raise BagError(msg)
    all_params = {'use_sim_time': True, **params}
    answers: dict[int, bytes] = {}
    sha = hashlib.sha256()
    published = misses = 0
    t0 = time.perf_counter()
    with lease_domain() as lease:
        ctx = Context()
        rclpy.init(context=ctx, domain_id=lease.domain_id)
        proc: subprocess.Popen[bytes] | None = None
        pred_node = None
        executor = SingleThreadedExecutor(context=ctx)
        try:
            if factory is not None:
                pred_node = factory(ctx, [Parameter(k, value=v) for k, v in all_params.items()])
                executor.add_node(pred_node)
            else:
                args = [a for k, v in all_params.items() for a in ('-p', f'{k}:={_ros_arg(v)}')]
                proc = subprocess.Popen(
                    [str(_executable(name)), '--ros-args', *args],
                    env=dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id)),
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            harness = Node('replay_predict', context=ctx)
            executor.add_node(harness)
            clock_pub = harness.create_publisher(Clock, '/clock', CLOCK_QOS)
            pose_cls = message_class('geometry_msgs/msg/PoseStamped')
            in_pub = harness.create_publisher(pose_cls, INPUT_TOPIC, DATA_QOS)
            truth_pub = harness.create_publisher(pose_cls, TRUTH_TOPIC, DATA_QOS)

            def on_path(data: bytes) -> None:  # raw: parsed later, outside the lockstep loop
                answers.setdefault(path_stamp_ns(data), data)

            out_sub = harness.create_subscription(
                PathMsg, OUTPUT_TOPIC, on_path, DATA_QOS, raw=True
            )

            def matched() -> bool:
                if in_pub.get_subscription_count() == 0 or out_sub.get_publisher_count() == 0:
                    return False
                return pred_node is None or _subscriptions_matched(pred_node)

            connect_s = 30.0 if proc is not None else 10.0
            if not spin_until(executor, matched, connect_s, SPIN_PERIOD_S):
                msg = f'{name}: the predictor did not connect to {INPUT_TOPIC}/{OUTPUT_TOPIC}'
                raise BagError(msg)
            if pred_node is None:  # the subscriber side of discovery: give it time
                spin_for(executor, SETTLE_S * 4, SPIN_PERIOD_S)
            truth = data.truth_messages
            j = 0
            for m, stamp in zip(data.messages, data.stamps_ns):
                stamp = int(stamp)
                clock = Clock()
                ns_to_stamp(stamp, clock.clock)
                clock_pub.publish(clock)
                while j < len(truth) and truth[j].log_time <= m.log_time:  # the same tick's truth
                    truth_pub.publish(truth[j].data)
                    j += 1
                in_pub.publish(m.data)
                sha.update(m.data)
                published += 1
                if not spin_until(executor, lambda s=stamp: s in answers, timeout_s, SPIN_PERIOD_S):
                    misses += 1
                    if misses >= max_misses and not answers:
                        msg = f'{name}: no answer to the first {misses} inputs'
                        raise BagError(msg)
            spin_for(executor, 0.05, SPIN_PERIOD_S)
        finally:
            if pred_node is not None:
                close = getattr(pred_node, 'close', None)
                if callable(close):
                    close()
            executor.shutdown(timeout_sec=1.0)
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
            rclpy.try_shutdown(context=ctx)
    paths = [(int(s), answers[int(s)]) for s in data.stamps_ns if int(s) in answers]
    bare = PredictorScore(
        name,
        (),
        {},
        inputs=published,
        answers=len(paths),
        misses=misses,
        input_sha256=sha.hexdigest(),
        wall_s=time.perf_counter() - t0,
    )
    return paths, bare


def _ros_arg(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    return str(value)


def path_stamp_ns(data: bytes) -> int:
    """``header.stamp`` [ns] of a serialized nav_msgs/Path (CDR, little endian)."""
    sec, nsec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nsec


def path_arrays(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose stamps [ns] (n,), positions (n, 3) and quaternions xyzw (n, 4) of a serialized Path.

    A direct CDR walk (header, then per PoseStamped: stamp, frame_id, 7 float64 aligned to 8),
    ~10x faster than rclpy's deserialisation of a long Path; the tests check it against rclpy.
    """
    if data[:2] != b'\x00\x01':
        msg = f'Path: only little-endian CDR is supported, got encapsulation {data[:4]!r}'
        raise BagError(msg)

    def align(pos: int, n: int) -> int:
        return 4 + ((pos - 4 + n - 1) & ~(n - 1))

    pos = 4 + 8
    (n_frame,) = struct.unpack_from('<I', data, pos)
    pos = align(pos + 4 + n_frame, 4)
    (count,) = struct.unpack_from('<I', data, pos)
    pos += 4
    stamps = np.empty(count, dtype=np.int64)
    values = np.empty((count, 7))
    for i in range(count):
        pos = align(pos, 4)
        sec, nsec, n_frame = struct.unpack_from('<iII', data, pos)
        stamps[i] = sec * 1_000_000_000 + nsec
        pos = align(pos + 12 + n_frame, 8)
        values[i] = struct.unpack_from('<7d', data, pos)
        pos += 56
    return stamps, values[:, :3], values[:, 3:]


def forecasts(
    paths: Sequence[tuple[int, bytes]], horizons_s: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Origins [s] (n,) and forecasts (n, k, 3) of serialized Paths at each horizon (NaN if absent).

    The forecast at ``h`` is the pose stamped ``t + h`` (within half a path step).
    """
    n, k = len(paths), len(horizons_s)
    origin = np.array([t for t, _ in paths], dtype=np.int64)
    out = np.full((n, k, 3), np.nan)
    z_sel, q_sel, where = [], [], []
    offsets = np.array([int(round(h * 1e9)) for h in horizons_s], dtype=np.int64)
    for i, (t, data) in enumerate(paths):
        st, pos, quat = path_arrays(data)
        if st.size == 0:
            continue
        step = int(np.median(np.diff(st))) if st.size > 1 else 0
        idx = np.abs(st[None, :] - (t + offsets)[:, None]).argmin(axis=1)
        for j, ix in enumerate(idx):
            if abs(int(st[ix]) - int(t + offsets[j])) <= max(step // 2, 1_000_000):
                z_sel.append(pos[ix, 2])
                q_sel.append(quat[ix])
                where.append((i, j))
    if where:
        ii, jj = np.array(where).T
        out[ii, jj] = hrp_of_poses(z_sel, q_sel)
    return origin / 1e9, out


def score(
    data: ReplayInput,
    paths: Sequence[tuple[int, bytes]],
    name: str,
    horizons_s: Sequence[float],
    warmup_fraction: float,
    **run: Any,
) -> PredictorScore:
    """The :class:`PredictorScore` of predictor ``name``'s Paths (``run``: its other fields)."""
    t, pred = forecasts(paths, horizons_s)
    n_in = data.stamps_ns.size
    t_warm = data.stamps_ns[min(int(warmup_fraction * n_in), n_in - 1)] / 1e9 if n_in else math.inf
    scored = t >= t_warm
    tq = t[scored, None] + np.asarray(horizons_s, dtype=float)[None, :]
    truth = truth_at(data.truth_t_s, data.truth_hrp, tq)
    return score_forecasts(name, horizons_s, DOFS, pred[scored], truth, **run)


def replay_predict(
    bag: str | os.PathLike[str],
    predictors: Sequence[str],
    horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
    *,
    warmup_fraction: float = 0.5,
    params: Mapping[str, Any] | None = None,
    factories: Mapping[str, NodeFactory] | None = None,
    mode: str = 'auto',
    timeout_s: float = 2.0,
    progress: Callable[[str], None] | None = None,
) -> list[PredictorScore]:
    """Replay one recorded run into each predictor in turn and score it (see module docstring).

    Args:
        predictors: predictor names (``fft_kalman``, ``ar``, ``persistence``, ...).
        horizons_s: forecast horizons to score [s], each > 0.
        warmup_fraction: leading fraction of the inputs not scored, in [0, 1).
        params: parameter overrides for every predictor node.
        factories: ``{name: factory(context, overrides) -> Node}`` to use instead of
            :mod:`wave_predictor.nodes` (tests, custom predictors).
        mode: ``auto`` (in-process if possible), ``inprocess`` or ``subprocess``.
        timeout_s: wall time to wait for each answer.

    Raises:
        BagError: unreadable bag, missing topics, bad arguments, or input that differed
            between predictors.
    """
    hs = tuple(float(h) for h in horizons_s)
    if not hs or any(not (h > 0 and math.isfinite(h)) for h in hs):
        msg = f'horizons must be positive and finite, got {list(horizons_s)}'
        raise BagError(msg)
    if not 0.0 <= warmup_fraction < 1.0:
        msg = f'warmup_fraction must be in [0, 1), got {warmup_fraction}'
        raise BagError(msg)
    if not predictors:
        msg = 'no predictors given'
        raise BagError(msg)
    data = load_input(bag)
    results = []
    for name in predictors:
        if progress:
            progress(f'{name}: replaying {len(data.messages)} inputs ...')
        factory = (factories or {}).get(name)
        try:
            paths, bare = run_predictor(
                data,
                name,
                run_params(bag, data, name, params),
                factory=factory,
                mode=mode,
                timeout_s=timeout_s,
            )
        except BagError as exc:
            nan = {d: (math.nan,) * len(hs) for d in DOFS}
            results.append(PredictorScore(name, hs, nan, (0,) * len(hs), error=str(exc)))
            continue
        if bare.input_sha256 != data.sha256:
            msg = f'{name}: replayed input differs from the bag ({bare.input_sha256} != {data.sha256})'
            raise BagError(msg)
        run = {
            k: getattr(bare, k) for k in ('inputs', 'answers', 'misses', 'input_sha256', 'wall_s')
        }
        results.append(score(data, paths, name, hs, warmup_fraction, **run))
    hashes = {r.input_sha256 for r in results if not r.error}
    if len(hashes) > 1:
        msg = f'predictors got different inputs: {sorted(hashes)}'
        raise BagError(msg)
    return results


def league_table(results: Sequence[PredictorScore], title: str = '') -> str:
    """NRMSE per horizon (rows: predictors, best first; one block per dof), answers, misses,
    wall time, and the input's SHA-256 if it was the same for every predictor."""
    shas = sorted({r.input_sha256 for r in results if r.input_sha256})
    footer = ''
    if len(shas) == 1:
        footer = (
            f'input: {results[0].inputs} messages, sha256 {shas[0]} '
            '(byte-identical for every predictor)'
        )
    return _league_table(results, title, columns=RUN_COLUMNS, ranked=True, footer=footer)


def results_json(results: Sequence[PredictorScore]) -> dict[str, Any]:
    """JSON-able results (NaN as null)."""
    return {
        r.predictor: {
            'horizons_s': list(r.horizons_s),
            'nrmse': {d: [json_value(v) for v in r.nrmse[d]] for d in DOFS},
            'n_scored': list(r.n_scored),
            'inputs': r.inputs,
            'answers': r.answers,
            'misses': r.misses,
            'input_sha256': r.input_sha256,
            'wall_s': round(r.wall_s, 3),
            'error': r.error,
        }
        for r in results
    }


def _parse_params(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        if not sep or not key:
            msg = f'--param {item!r} is not of the form name:=value'
            raise BagError(msg)
        try:
            out[key] = parse_yaml(value)
        except yaml.YAMLError as exc:
            msg = f'--param {item!r}: {yaml_problem(exc)}'
            raise BagError(msg) from None
    return out


def path_horizon_s(bag: str | os.PathLike[str], overrides: Mapping[str, Any]) -> float:
    """How far the replayed predictors' Paths reach [s]: ``--param horizon_s``, else the run's
    (``params/predictor.yaml``), else the predictor default (PredictorSettings.horizon_s)."""
    value = overrides.get('horizon_s', recorded_params(bag).get('horizon_s'))
    return float(PredictorSettings().horizon_s if value is None else value)


def replay_predict_main(argv: Sequence[str] | None = None) -> int:
    """``wavecomp replay-predict BAG --predictors a,b,c [--horizons H ...] ...``.

    Exit 0: every predictor scored at every horizon; 1: a predictor failed, or a horizon was not
    scored (said on stderr); 2: bad input (no bag, an unreadable one, a bad --param).
    """
    parser = argparse.ArgumentParser(
        prog='wavecomp replay-predict',
        description='Replay one recorded run into several predictors; print the league table.',
    )
    parser.add_argument('bag', help='bag directory (runs/<run_id>) or .mcap file')
    parser.add_argument(
        '--predictors',
        required=True,
        help='comma-separated predictor names, e.g. fft_kalman,ar,persistence',
    )
    parser.add_argument(
        '--horizons',
        nargs='+',
        type=float,
        default=None,
        metavar='S',
        help='horizons to score [s] (default: those of '
        f'{", ".join(f"{h:g}" for h in DEFAULT_HORIZONS_S)} s that the Paths reach, i.e. up to '
        "the predictors' horizon_s: the run's, else --param horizon_s:=H, else 1 s)",
    )
    parser.add_argument(
        '--warmup-fraction',
        type=float,
        default=0.5,
        help='leading fraction of the inputs not scored (default 0.5)',
    )
    parser.add_argument(
        '--param',
        nargs='+',
        default=[],
        metavar='NAME:=VALUE',
        help='parameter override for every predictor node',
    )
    parser.add_argument('--mode', choices=('auto', 'inprocess', 'subprocess'), default='auto')
    parser.add_argument(
        '--timeout', type=float, default=2.0, help='seconds to wait for each forecast'
    )
    parser.add_argument('--json', metavar='FILE', help='also write the results as JSON')
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.predictors.split(',') if n.strip()]
    try:
        params = _parse_params(args.param)
    except BagError as exc:
        print(f'wavecomp replay-predict: error: {exc}', file=sys.stderr)
        return 2
    horizons = args.horizons
    if horizons is None:
        reach = path_horizon_s(args.bag, params)
        horizons = [h for h in DEFAULT_HORIZONS_S if h <= reach + 1e-9] or [reach]
    try:
        results = replay_predict(
            args.bag,
            names,
            horizons,
            warmup_fraction=args.warmup_fraction,
            params=params,
            mode=args.mode,
            timeout_s=args.timeout,
            progress=lambda s: print(s, file=sys.stderr, flush=True),
        )
    except BagError as exc:  # no bag there, an unreadable one, or one without what it needs
        print(f'wavecomp replay-predict: error: {exc}', file=sys.stderr)
        return 2
    # a horizon no forecast reached is said, never left as a silent nan column (issue 18)
    unscored = [
        (r.predictor, h)
        for r in results
        if not r.error
        for h, n in zip(r.horizons_s, r.n_scored)
        if not n
    ]
    if unscored:
        hs = sorted({h for _p, h in unscored})
        print(
            f'wavecomp replay-predict: not scored (nan): horizon(s) {", ".join(f"{h:g}" for h in hs)} '
            f's for {", ".join(sorted({p for p, _h in unscored}))}: no forecast pose at t + h '
            '(a horizon beyond the Path\'s horizon_s: pass --param horizon_s:=H to forecast that '
            'far) or no truth there',
            file=sys.stderr,
        )
    print(league_table(results, f'replay-predict {args.bag}'))
    if args.json:
        write_json(args.json, results_json(results))
    return 1 if any(r.error for r in results) or unscored else 0


if __name__ == '__main__':
    sys.exit(replay_predict_main())
