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
   recorded /deck/pose_true (linear interpolation at ``t + h``) after the first
   ``warmup_fraction`` of the inputs: ``NRMSE(h) = RMSE / std(truth)`` per heave, roll, pitch.

Every predictor gets byte-identical input: the SHA-256 of the bytes actually published is
recorded per predictor and checked to equal the bag's; the league table prints it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import BagError
from .reader import bag_info, read_messages
from .records import BagMessage

INPUT_TOPIC = '/deck/pose_filtered'
TRUTH_TOPIC = '/deck/pose_true'
OUTPUT_TOPIC = '/deck/pose_predicted'
DOFS = ('heave', 'roll', 'pitch')
DEFAULT_HORIZONS_S = (0.25, 0.5, 1.0, 2.0)
COMMON_PARAMS = ('horizon_s', 'path_dt_s', 'sample_dt_s', 'gap_reset_s')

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


@dataclass(frozen=True)
class PredictorScore:
    """One predictor's result on the replayed input."""

    predictor: str
    horizons_s: tuple[float, ...]
    nrmse: Mapping[str, tuple[float, ...]]  # dof -> per horizon
    inputs: int
    answers: int
    misses: int
    input_sha256: str  # of the bytes published to this predictor
    wall_s: float
    error: str = ''
    n_scored: tuple[int, ...] = field(default=())


def _find(info_topics: Sequence[str], suffix: str) -> str | None:
    return next((t for t in info_topics if t.rstrip('/').endswith(suffix.lstrip('/'))), None)


def _pose_hrp(msgs: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and (n, 3) [heave, roll, pitch] of PoseStamped-like messages."""
    from scipy.spatial.transform import Rotation

    if not msgs:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    t = np.array(
        [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs], dtype=np.int64
    )
    q = np.array(
        [
            [m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w]
            for m in msgs
        ],
        dtype=float,
    )
    z = np.array([m.pose.position.z for m in msgs], dtype=float)
    ok = np.linalg.norm(q, axis=1) > 1e-9
    rpy = np.full((len(msgs), 3), np.nan)
    if ok.any():
        rpy[ok] = Rotation.from_quat(q[ok]).as_euler('xyz')  # REP-103, as wavecomp_common.pose
    return t, np.column_stack([z, rpy[:, 0], rpy[:, 1]])


def load_input(bag: str | os.PathLike[str]) -> ReplayInput:
    """The input (/deck/pose_filtered bytes) and truth (/deck/pose_true) of a recorded run."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message

    info = bag_info(bag)
    names = [t.name for t in info.topics]
    topic_in, topic_truth = _find(names, INPUT_TOPIC), _find(names, TRUTH_TOPIC)
    if topic_in is None or topic_truth is None:
        msg = f'{bag}: needs {INPUT_TOPIC} and {TRUTH_TOPIC}; it has {sorted(names)}'
        raise BagError(msg)
    inputs, truth = [], []
    for m in read_messages(bag, topics=[topic_in, topic_truth]):
        (inputs if m.topic == topic_in else truth).append(m)
    if not inputs:
        msg = f'{bag}: no {INPUT_TOPIC} messages'
        raise BagError(msg)
    stamps, _ = _pose_hrp([deserialize_message(m.data, PoseStamped) for m in inputs])
    tt, hrp = _pose_hrp([deserialize_message(m.data, PoseStamped) for m in truth])
    order = np.argsort(tt, kind='stable')
    tt, hrp = tt[order], hrp[order]
    keep = (
        np.concatenate([[True], np.diff(tt) > 0]) & np.all(np.isfinite(hrp), axis=1)
        if tt.size
        else np.zeros(0, dtype=bool)
    )
    digest = hashlib.sha256(b''.join(m.data for m in inputs)).hexdigest()
    return ReplayInput(
        tuple(inputs),
        stamps,
        digest,
        tt[keep] / 1e9,
        hrp[keep],
        tuple(truth),
        info.custom_data.get('predictor', ''),
    )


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
    import yaml

    keep_all = bool(predictor) and predictor == data.run_predictor
    params: dict[str, Any] = {}
    directory = Path(bag) if Path(bag).is_dir() else Path(bag).parent
    path = directory / 'params' / 'predictor.yaml'
    if path.is_file():
        doc = yaml.safe_load(path.read_text()) or {}
        for section in doc.values():  # {node_name: {ros__parameters: {...}}}
            if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
                params.update(
                    {
                        k: v
                        for k, v in section['ros__parameters'].items()
                        if (keep_all or k in COMMON_PARAMS) and k != 'use_sim_time'
                    }
                )
    if 'sample_dt_s' not in params and data.stamps_ns.size > 1:
        params['sample_dt_s'] = float(np.median(np.diff(data.stamps_ns))) / 1e9
    params.update(overrides or {})
    return params


def inprocess_factory(name: str) -> NodeFactory | None:
    """In-process constructor of predictor ``name`` from :mod:`wave_predictor.nodes` (or None)."""
    try:
        import importlib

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
    import rclpy
    from nav_msgs.msg import Path as PathMsg
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from wavecomp_common.contract import CLOCK_QOS, DATA_QOS
    from wavecomp_common.domain import lease_domain
    from wavecomp_common.time_utils import ns_to_stamp

    from .msgdefs import message_class
    from .replay import SETTLE_S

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

            _spin_until(
                executor,
                matched,
                30.0 if proc is not None else 10.0,
                f'{name}: the predictor did not connect to {INPUT_TOPIC}/{OUTPUT_TOPIC}',
            )
            if pred_node is None:  # the subscriber side of discovery: give it time
                _spin_until(executor, lambda: False, SETTLE_S * 4, '', raise_=False)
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
                if not _spin_until(
                    executor, lambda s=stamp: s in answers, timeout_s, '', raise_=False
                ):
                    misses += 1
                    if misses >= max_misses and not answers:
                        msg = f'{name}: no answer to the first {misses} inputs'
                        raise BagError(msg)
            _spin_until(executor, lambda: False, 0.05, '', raise_=False)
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
    score = PredictorScore(
        name, (), {}, published, len(paths), misses, sha.hexdigest(), time.perf_counter() - t0
    )
    return paths, score


def _ros_arg(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    return str(value)


def _spin_until(
    executor: Any, cond: Callable[[], bool], timeout_s: float, what: str, raise_: bool = True
) -> bool:
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            if raise_:
                raise BagError(what)
            return False
        executor.spin_once(timeout_sec=0.005)
    return True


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
    from scipy.spatial.transform import Rotation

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
        q = np.array(q_sel)
        ok = np.linalg.norm(q, axis=1) > 1e-9
        rpy = np.full((len(where), 3), np.nan)
        if ok.any():
            rpy[ok] = Rotation.from_quat(q[ok]).as_euler('xyz')  # REP-103
        rows = np.column_stack([np.array(z_sel), rpy[:, 0], rpy[:, 1]])
        ii, jj = np.array(where).T
        out[ii, jj] = rows
    return origin / 1e9, out


def score(
    data: ReplayInput,
    paths: Sequence[tuple[int, bytes]],
    horizons_s: Sequence[float],
    warmup_fraction: float,
) -> tuple[dict[str, tuple[float, ...]], tuple[int, ...]]:
    """NRMSE per dof and horizon, and the number of scored forecasts per horizon."""
    t, pred = forecasts(paths, horizons_s)
    if data.stamps_ns.size:
        t_warm = (
            data.stamps_ns[min(int(warmup_fraction * data.stamps_ns.size), data.stamps_ns.size - 1)]
            / 1e9
        )
    else:
        t_warm = math.inf
    nrmse: dict[str, list[float]] = {d: [] for d in DOFS}
    counts = []
    tt = data.truth_t_s
    for j, h in enumerate(horizons_s):
        tq = t + h
        inside = (
            (t >= t_warm) & (tq >= tt[0]) & (tq <= tt[-1])
            if tt.size > 1
            else np.zeros(t.size, dtype=bool)
        )
        n_ok = 0
        for d, dof in enumerate(DOFS):
            truth = (
                np.interp(tq, tt, data.truth_hrp[:, d]) if tt.size > 1 else np.full(t.size, np.nan)
            )
            ok = inside & np.isfinite(pred[:, j, d]) & np.isfinite(truth)
            n_ok = max(n_ok, int(ok.sum()))
            if ok.sum() < 2:
                nrmse[dof].append(math.nan)
                continue
            rmse = float(np.sqrt(np.mean((pred[ok, j, d] - truth[ok]) ** 2)))
            sd = float(np.std(truth[ok]))
            nrmse[dof].append(rmse / sd if sd > 0 else math.inf)
        counts.append(n_ok)
    return {d: tuple(v) for d, v in nrmse.items()}, tuple(counts)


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
            results.append(
                PredictorScore(
                    name,
                    hs,
                    {d: (math.nan,) * len(hs) for d in DOFS},
                    0,
                    0,
                    0,
                    '',
                    0.0,
                    str(exc),
                    (0,) * len(hs),
                )
            )
            continue
        if bare.input_sha256 != data.sha256:
            msg = f'{name}: replayed input differs from the bag ({bare.input_sha256} != {data.sha256})'
            raise BagError(msg)
        nrmse, counts = score(data, paths, hs, warmup_fraction)
        results.append(
            PredictorScore(
                name,
                hs,
                nrmse,
                bare.inputs,
                bare.answers,
                bare.misses,
                bare.input_sha256,
                bare.wall_s,
                '',
                counts,
            )
        )
    hashes = {r.input_sha256 for r in results if not r.error}
    if len(hashes) > 1:
        msg = f'predictors got different inputs: {sorted(hashes)}'
        raise BagError(msg)
    return results


def league_table(results: Sequence[PredictorScore], title: str = '') -> str:
    """NRMSE per horizon (rows: predictors; one block per dof), answers, misses, wall time."""
    if not results:
        return ''
    hs = results[0].horizons_s
    width = max(12, *(len(r.predictor) for r in results))
    lines = [title] if title else []
    for dof in DOFS:
        head = f'{"NRMSE " + dof:<{width}}' + ''.join(f'{f"{h:g} s":>9}' for h in hs)
        if dof == DOFS[0]:
            head += f'{"answers":>9}{"misses":>8}{"wall s":>8}'
        lines += [head, '-' * len(head)]
        ranked = sorted(results, key=lambda r: (math.isnan(r.nrmse[dof][0]), r.nrmse[dof][0]))
        for r in ranked:
            row = f'{r.predictor:<{width}}' + ''.join(f'{v:9.3f}' for v in r.nrmse[dof])
            if dof == DOFS[0]:
                row += f'{r.answers:9d}{r.misses:8d}{r.wall_s:8.1f}'
                if r.error:
                    row += f'  error: {r.error}'
            lines.append(row)
        lines.append('')
    shas = sorted({r.input_sha256 for r in results if r.input_sha256})
    if len(shas) == 1:
        lines.append(
            f'input: {results[0].inputs} messages, sha256 {shas[0]} '
            '(byte-identical for every predictor)'
        )
    return '\n'.join(lines).rstrip()


def results_json(results: Sequence[PredictorScore]) -> dict[str, Any]:
    """JSON-able results (NaN as null)."""

    def clean(v: float) -> float | None:
        return None if not math.isfinite(v) else round(v, 6)

    return {
        r.predictor: {
            'horizons_s': list(r.horizons_s),
            'nrmse': {d: [clean(v) for v in r.nrmse[d]] for d in DOFS},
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
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        if not sep or not key:
            msg = f'--param {item!r} is not of the form name:=value'
            raise BagError(msg)
        out[key] = yaml.safe_load(value)
    return out


def replay_predict_main(argv: Sequence[str] | None = None) -> int:
    """``wavecomp replay-predict BAG --predictors a,b,c [--horizons H ...] ...``; exit 0/1/2."""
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
        default=list(DEFAULT_HORIZONS_S),
        metavar='S',
        help='horizons to score [s]',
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
        results = replay_predict(
            args.bag,
            names,
            args.horizons,
            warmup_fraction=args.warmup_fraction,
            params=_parse_params(args.param),
            mode=args.mode,
            timeout_s=args.timeout,
            progress=lambda s: print(s, file=sys.stderr, flush=True),
        )
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    print(league_table(results, f'replay-predict {args.bag}'))
    if args.json:
        Path(args.json).write_text(json.dumps(results_json(results), indent=2) + '\n')
    return 1 if any(r.error for r in results) else 0


if __name__ == '__main__':
    sys.exit(replay_predict_main())
