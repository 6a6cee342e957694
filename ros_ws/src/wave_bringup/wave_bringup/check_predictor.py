"""``wavecomp check-predictor``: the predictor contract, checked against a running predictor node.

Starts the predictor as a run would (a built-in or plugin NAME, or an external ``--command``, with
the params file the graph would give it, on a leased domain, sim time from this checker's
/clock), drives it in lockstep with a synthetic deck on /deck/pose_filtered and checks what it
answers on /deck/pose_predicted and /diagnostics (DESIGN.md §4-5, docs/predictor_api.md §6):

1. one Path per input within the deadline, stamped with the input stamp (lockstep);
2. frame ``world``, ``round(horizon_s / path_dt_s) + 1`` poses stamped ``t + i·path_dt_s``;
3. forecasts once warmed up, finite and inside the controller's plausibility bounds;
4. NaN and zero-quaternion inputs answered (coasted forecast or empty Path);
5. out-of-order and duplicate stamps not answered;
6. frozen (constant) input answered;
7. after an input gap longer than ``gap_reset_s``: every tick answered, forecasts again;
8. a heartbeat on /diagnostics under its node name (``/wave_predictor``).

Prints a pass/fail table; exit 0 if every check passes, 1 if one fails, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from wave_bringup.cli import _parse_set
from wave_bringup.config import EXTERNAL_PREDICTOR, _merge, load_config
from wave_bringup.graph import node_specs
from wave_bringup.orchestrator import node_command, ros_env, write_params_file
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import CLOCK_QOS, DATA_QOS, DIAG_QOS
from wavecomp_common.domain import lease_domain
from wavecomp_common.guard import start_guard
from wavecomp_common.node_main import PARENT_FD_ENV
from wavecomp_common.pose import pose_to_vector, quat_from_rpy
from wavecomp_common.spin import spin_for, spin_until
from wavecomp_common.time_utils import NS, ns_to_stamp

#: wall time to wait for the predictor's endpoints to match [s]
CONNECT_S = 30.0
#: wall time an unanswerable input (stale stamp) is given to be answered anyway [s]
QUIET_S = 0.3
#: tolerance on a pose stamp against t + i·path_dt_s [ns] (rounding to whole nanoseconds)
STAMP_TOL_NS = 1000
#: answerable inputs in a row without an answer after which the check stops
MAX_MISSES = 20


class _Unresponsive(Exception):
    """The predictor stopped answering (args[0]: inputs sent)."""


@dataclass
class Check:
    """One row of the table."""

    name: str
    ok: bool
    detail: str


@dataclass
class Probe:
    """What was sent and what came back (by input stamp)."""

    answers: dict[int, list[Any]] = field(default_factory=dict)
    latency_s: list[float] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)
    diag_names: set[str] = field(default_factory=set)


def deck_pose(t_s: float) -> tuple[float, float, float, float, float]:
    """Synthetic deck (z [m], roll [rad], pitch [rad], x, y) at t: a few seconds of irregular sea."""
    z = 0.3 * math.sin(2 * math.pi * 0.15 * t_s) + 0.1 * math.sin(2 * math.pi * 0.23 * t_s + 1.0)
    roll = 0.03 * math.sin(2 * math.pi * 0.11 * t_s)
    pitch = 0.02 * math.sin(2 * math.pi * 0.19 * t_s + 0.5)
    return z, roll, pitch, 1.5, -0.4


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp check-predictor',
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        'name', nargs='?', help='a built-in or installed predictor (wavecomp predictors)'
    )
    p.add_argument(
        '--command',
        metavar='"CMD ..."',
        help='an external predictor node (docs/predictor_api.md §6)',
    )
    p.add_argument(
        '--config', type=Path, help='experiment YAML whose predictor settings the node gets'
    )
    p.add_argument(
        '--set', action='append', default=[], metavar='KEY=VALUE', help='config override'
    )
    p.add_argument(
        '--deadline',
        type=float,
        help="wall time an answer may take [s] (default: the config's run.deadline_timeout_s)",
    )
    p.add_argument('--warmup', type=int, default=250, help='lockstep ticks before the checks (250)')
    p.add_argument('--keep-log', type=Path, help="write the predictor's output to this file")
    return p


def main(argv: list[str] | None = None) -> int:

    args = build_parser().parse_args(argv)
    if bool(args.name) == bool(args.command):
        print('wavecomp check-predictor: give a predictor NAME or --command CMD', file=sys.stderr)
        return 2
    try:
        run: dict[str, Any] = (
            {'predictor': EXTERNAL_PREDICTOR, 'predictor_command': args.command}
            if args.command
            else {'predictor': args.name}
        )
        cfg = load_config(args.config, _merge(_parse_set(args.set), {'run': run}))
    except (ConfigError, ValueError) as exc:
        print(f'wavecomp check-predictor: {exc}', file=sys.stderr)
        return 2
    spec = next(s for s in node_specs(cfg) if s.role == 'predictor')
    deadline = cfg.run.deadline_timeout_s if args.deadline is None else args.deadline
    label = args.command or args.name
    checks = check_contract(spec, deadline, args.warmup, args.keep_log)
    print(f'check-predictor: {label}')
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(f'  {"PASS" if c.ok else "FAIL"}  {c.name:<{width}}  {c.detail}')
    failed = [c for c in checks if not c.ok]
    print(f'{len(checks) - len(failed)}/{len(checks)} checks passed')
    return 1 if failed else 0


def check_contract(spec: Any, deadline_s: float, warmup: int, keep_log: Path | None) -> list[Check]:
    """Run the predictor of node spec ``spec`` and check it (the rows of the table)."""

    params = spec.params
    dt_ns = int(round(float(params['sample_dt_s']) * NS))
    path_dt_ns = int(round(float(params['path_dt_s']) * NS))
    n_poses = int(round(float(params['horizon_s']) / float(params['path_dt_s']))) + 1
    gap_ns = int(round(float(params['gap_reset_s']) * NS))
    max_pos = float(params.get('max_abs_position_m', 20.0))
    max_ang = float(params.get('max_abs_angle_rad', 0.8))
    probe = Probe()
    rows: list[Check] = []
    with tempfile.TemporaryDirectory(prefix='wavecomp_check_') as tmp, lease_domain() as lease:
        pfile = Path(tmp) / 'predictor.yaml'
        write_params_file(pfile, replace(spec, use_sim_time=True))
        log = open(keep_log or Path(tmp) / 'predictor.log', 'wb')  # noqa: SIM115 - closed below
        # as the orchestrator starts a node: the domain lease's descriptor goes with it (the
        # domain stays leased while the node lives, even if this checker is killed first), and
        # a lifeline pipe whose EOF stops a built-in node when the checker is gone
        lifeline = os.pipe()
        env = ros_env(lease.domain_id)
        env[PARENT_FD_ENV] = str(lifeline[0])
        proc = subprocess.Popen(
            node_command(spec, pfile),
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            pass_fds=(lifeline[0], lease.fileno()),  # same process group: a kill of ours reaches it
        )
        # an external command cannot watch the lifeline itself: a guard stops it if we are killed
        guard = start_guard(proc.pid, lifeline[0], str(pfile), env) if spec.command else None
        os.close(lifeline[0])
        ctx = Context()
        rclpy.init(context=ctx, domain_id=lease.domain_id)
        ex = SingleThreadedExecutor(context=ctx)
        node = rclpy.create_node('wavecomp_check_predictor', context=ctx)
        ex.add_node(node)
        try:
            clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS)
            pub = node.create_publisher(PoseStamped, '/deck/pose_filtered', DATA_QOS)
            sent_at: dict[int, float] = {}

            def on_path(msg: Any) -> None:
                t = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
                probe.answers.setdefault(t, []).append(msg)
                if t in sent_at and len(probe.answers[t]) == 1:
                    probe.latency_s.append(time.monotonic() - sent_at[t])

            sub = node.create_subscription(PathMsg, '/deck/pose_predicted', on_path, DATA_QOS)
            node.create_subscription(
                DiagnosticArray,
                '/diagnostics',
                lambda m: probe.diag_names.update(s.name for s in m.status),
                DIAG_QOS,
            )

            def connected() -> bool:
                return pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0

            if not spin_until(ex, lambda: connected() or proc.poll() is not None, CONNECT_S):
                return [Check('starts and connects', False, f'no match within {CONNECT_S:g} s')]
            if proc.poll() is not None:
                return [Check('starts and connects', False, f'exited with code {proc.returncode}')]
            spin_for(ex, 0.5)  # the other side of discovery
            rows.append(Check('starts and connects', True, f'domain {lease.domain_id}'))
            t_ns = [3 * NS]

            streak = [0]  # inputs in a row without an answer

            def send(
                stamp: int, pose: tuple[float, ...] | None, quat: Any = None, expect: bool = True
            ) -> bool:
                """Publish /clock and a pose stamped ``stamp``; True if answered in time.

                MAX_MISSES answerable inputs in a row without an answer end the check
                (:class:`_Unresponsive`): a dead or starved node costs seconds, not minutes."""
                clock = Clock()
                ns_to_stamp(stamp, clock.clock)
                clock_pub.publish(clock)
                m = PoseStamped()
                m.header.frame_id = 'world'
                ns_to_stamp(stamp, m.header.stamp)
                if pose is None:
                    nan = float('nan')
                    m.pose.position.x = m.pose.position.y = m.pose.position.z = nan
                    m.pose.orientation.x = m.pose.orientation.y = nan
                    m.pose.orientation.z = m.pose.orientation.w = nan
                else:
                    z, roll, pitch, x, y = pose
                    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
                    q = quat if quat is not None else quat_from_rpy(roll, pitch, 0.25)
                    o = m.pose.orientation
                    o.x, o.y, o.z, o.w = (float(v) for v in q)
                sent_at[stamp] = time.monotonic()
                pub.publish(m)
                ok = spin_until(ex, lambda: stamp in probe.answers, deadline_s, 0.002)
                if not ok:
                    probe.missed.append(stamp)
                if expect:
                    streak[0] = 0 if ok else streak[0] + 1
                    if streak[0] >= MAX_MISSES:
                        raise _Unresponsive(len(sent_at))
                return ok

            def tick(pose: tuple[float, ...] | None = None, quat: Any = None) -> int:
                t_ns[0] += dt_ns
                s = t_ns[0]
                send(s, deck_pose(s / NS) if pose is None and quat is None else pose, quat)
                return s

            try:
                warm = [tick() for _ in range(warmup)]
                rows += _answer_checks(probe, warm, deadline_s)
                rows += _path_checks(probe, warm, n_poses, path_dt_ns, max_pos, max_ang)
                t_ns[0] += dt_ns
                s_nan = t_ns[0]
                send(s_nan, None)  # an all-NaN sample: the filter's answer to a frozen sensor
                rows.append(_answered('NaN input answered (coast or empty Path)', probe, s_nan))
                s_zq = tick(pose=deck_pose((t_ns[0] + dt_ns) / NS), quat=(0.0, 0.0, 0.0, 0.0))
                rows.append(_answered('zero-quaternion input answered', probe, s_zq))
                last = t_ns[0]
                rows.append(
                    _silent('out-of-order stamp not answered', probe, ex, send, last - dt_ns // 2)
                )
                n_before = len(probe.answers.get(last, []))
                send(last, deck_pose(last / NS), expect=False)  # a duplicate: no answer due
                spin_for(ex, QUIET_S)
                extra = len(probe.answers.get(last, [])) - n_before
                rows.append(
                    Check(
                        'duplicate stamp not answered',
                        extra == 0,
                        'no second Path' if extra == 0 else f'{extra} more Paths for stamp {last}',
                    )
                )
                frozen_pose = deck_pose(t_ns[0] / NS)
                frozen = [tick(pose=frozen_pose) for _ in range(20)]
                got = sum(1 for s in frozen if s in probe.answers)
                rows.append(Check('frozen (constant) input answered', got == 20, f'{got}/20 ticks'))
                t_ns[0] += 2 * gap_ns
                after = [tick() for _ in range(100)]
                got = [s for s in after if s in probe.answers]
                full = sum(
                    1 for s in after[-20:] if s in probe.answers and probe.answers[s][0].poses
                )
                rows.append(
                    Check(
                        f'after a {2 * gap_ns / NS:g} s gap: answered, forecasts again',
                        len(got) == len(after) and full == 20,
                        f'{len(got)}/{len(after)} answered, {full}/20 of the last with poses',
                    )
                )
                spin_for(ex, 0.2)
                name = f'/{spec.node_name}'
                rows.append(
                    Check(
                        f'heartbeat on /diagnostics as {name}',
                        name in probe.diag_names,
                        'seen'
                        if name in probe.diag_names
                        else f'statuses seen: {sorted(probe.diag_names)}',
                    )
                )
            except _Unresponsive as exc:
                rows.append(
                    Check(
                        'answers the inputs',
                        False,
                        f'no answer to {MAX_MISSES} inputs in a row (stopped after {exc.args[0]} '
                        f'inputs, deadline {deadline_s:g} s each)',
                    )
                )
            if proc.poll() is not None:
                rows.append(Check('still running', False, f'exited with code {proc.returncode}'))
        finally:
            ex.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            _stop_group(proc)
            os.close(lifeline[1])
            if guard is not None:
                guard.wait(timeout=10.0)
            log.close()
    return rows


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT to the predictor process, SIGKILL after 5 s; it is gone when this returns."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _answer_checks(probe: Probe, stamps: list[int], deadline_s: float) -> list[Check]:
    got = [s for s in stamps if s in probe.answers]
    lat = sorted(probe.latency_s) or [float('nan')]
    p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
    unexpected = sorted(set(probe.answers) - set(stamps))
    return [
        Check(
            'one Path per input within the deadline',
            len(got) == len(stamps),
            f'{len(got)}/{len(stamps)} answered within {deadline_s:g} s, p99 latency '
            f'{1e3 * p99:.1f} ms',
        ),
        Check(
            'Path stamped with the input stamp (lockstep)',
            not unexpected,
            'every answer carries its input stamp'
            if not unexpected
            else f'{len(unexpected)} Paths with stamps never sent (first {unexpected[0]} ns)',
        ),
    ]


def _path_checks(
    probe: Probe, stamps: list[int], n_poses: int, path_dt_ns: int, max_pos: float, max_ang: float
) -> list[Check]:

    paths = [(s, probe.answers[s][0]) for s in stamps if s in probe.answers]
    frame_bad = [s for s, p in paths if p.header.frame_id != 'world']
    full = [(s, p) for s, p in paths if p.poses]
    size_bad = [s for s, p in full if len(p.poses) != n_poses]
    stamp_err = 0
    values_bad = 0
    for s, p in full:
        for i, ps in enumerate(p.poses):
            t = ps.header.stamp.sec * 1_000_000_000 + ps.header.stamp.nanosec
            stamp_err = max(stamp_err, abs(t - (s + i * path_dt_ns)))
            v = pose_to_vector(ps.pose)
            if (
                ps.header.frame_id != 'world'
                or not all(math.isfinite(x) for x in v)
                or max(abs(v[0]), abs(v[1]), abs(v[2])) > max_pos
                or max(abs(v[3]), abs(v[4])) > max_ang
            ):
                values_bad += 1
    tail = stamps[-50:]
    warm_full = sum(1 for s in tail if s in probe.answers and probe.answers[s][0].poses)
    return [
        Check(
            f'frame world, {n_poses} poses per Path',
            not frame_bad and not size_bad and bool(full),
            f'{len(full)} Paths with poses'
            + (f', {len(frame_bad)} not in frame world' if frame_bad else '')
            + (f', {len(size_bad)} of the wrong length' if size_bad else ''),
        ),
        Check(
            'pose i stamped t + i·path_dt_s',
            bool(full) and stamp_err <= STAMP_TOL_NS,
            f'largest error {stamp_err} ns (tolerance {STAMP_TOL_NS} ns)',
        ),
        Check(
            'forecasts once warmed up, finite and plausible',
            warm_full == len(tail) and values_bad == 0,
            f'{warm_full}/{len(tail)} of the last ticks with poses, {values_bad} poses non-finite '
            f'or beyond {max_pos:g} m / {max_ang:g} rad',
        ),
    ]


def _valid_pose(ps: Any) -> bool:
    """Finite position and a unit quaternion (|q| within 1e-3 of 1)."""
    p, q = ps.pose.position, ps.pose.orientation
    vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    return all(math.isfinite(v) for v in vals) and abs(math.hypot(q.x, q.y, q.z, q.w) - 1.0) < 1e-3


def _answered(name: str, probe: Probe, stamp: int) -> Check:
    """An invalid input's tick is answered: an empty Path, or a coasted forecast of valid poses."""
    if stamp not in probe.answers:
        return Check(name, False, 'no answer within the deadline')
    poses = probe.answers[stamp][0].poses
    if not poses:
        return Check(name, True, 'empty Path')
    bad = sum(1 for ps in poses if not _valid_pose(ps))
    return Check(
        name,
        bad == 0,
        'coasted forecast' if bad == 0 else f'answered with {bad} invalid poses (NaN or not unit)',
    )


def _silent(name: str, probe: Probe, ex: Any, send: Any, stamp: int) -> Check:

    send(stamp, deck_pose(stamp / 1e9), expect=False)
    spin_for(ex, QUIET_S)
    ok = stamp not in probe.answers
    probe.missed = [s for s in probe.missed if s != stamp]
    return Check(name, ok, 'not answered' if ok else 'answered (it must be dropped)')


if __name__ == '__main__':
    sys.exit(main())
