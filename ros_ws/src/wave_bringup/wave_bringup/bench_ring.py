"""The stack floor: a minimal rclpy lockstep ring with the graph's message types, no project code.

``python -m wave_bringup.bench_ring [--executor single|events] [--ticks N] [--no-clock]
[--recorder]`` starts four processes besides the driver, each a bare rclpy node:

    driver --PoseStamped--> filter --PoseStamped--> predictor --Path(21 poses)--> controller
      ^                                                                              |
      +---------------------------- JointTrajectory (6 legs) <-----------------------+

The driver publishes /clock and a pose stamped with tick k's time, waits for the command that
carries that stamp, and goes on: the lockstep of the real graph, with nothing computed. With the
clock (default) every chain node runs on sim time and subscribes /clock, as the real nodes do;
``--recorder`` adds a raw subscriber to every topic. It prints ticks per second, the real-time
factor at 50 Hz and the CPU per tick of all processes: what the ROS stack alone costs, so that
``wavecomp bench``'s figures can be read against it (docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from typing import Any

from wavecomp_common.spin import EXECUTORS, make_executor

ROLES = ('filter', 'predictor', 'controller', 'recorder')
TOPICS = {
    'filter': '/ring/measured',
    'predictor': '/ring/filtered',
    'controller': '/ring/predicted',
}
NS = 1_000_000_000
DT_NS = 20_000_000  # 50 Hz


def _node(role: str, executor: str, clock: bool) -> None:
    """Run one chain role until killed."""
    import rclpy  # lazy: rclpy in the ring's processes only
    from geometry_msgs.msg import PoseStamped  # lazy: as rclpy
    from nav_msgs.msg import Path  # lazy: as rclpy
    from rclpy.executors import ExternalShutdownException  # lazy: as rclpy
    from rclpy.parameter import Parameter  # lazy: as rclpy
    from rosgraph_msgs.msg import Clock  # lazy: as rclpy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # lazy: as rclpy

    rclpy.init()
    params = [Parameter('use_sim_time', value=True)] if clock else []
    node = rclpy.create_node(f'ring_{role}', parameter_overrides=params)
    if role == 'recorder':
        for topic, cls in (
            ('/clock', Clock),
            ('/ring/measured', PoseStamped),
            ('/ring/filtered', PoseStamped),
            ('/ring/predicted', Path),
            ('/ring/command', JointTrajectory),
        ):
            node.create_subscription(cls, topic, lambda data: None, 100, raw=True)
    elif role == 'filter':
        pub = node.create_publisher(PoseStamped, '/ring/filtered', 100)
        node.create_subscription(PoseStamped, '/ring/measured', pub.publish, 100)
    elif role == 'predictor':
        pub = node.create_publisher(Path, '/ring/predicted', 100)

        def on_pose(msg: Any) -> None:
            path = Path()
            path.header = msg.header
            path.poses = [msg] * 21
            pub.publish(path)

        node.create_subscription(PoseStamped, '/ring/filtered', on_pose, 100)
    else:
        pub = node.create_publisher(JointTrajectory, '/ring/command', 100)

        def on_path(msg: Any) -> None:
            cmd = JointTrajectory()
            cmd.header = msg.header
            cmd.joint_names = [f'leg_{i}' for i in range(6)]
            point = JointTrajectoryPoint()
            point.positions = [msg.poses[0].pose.position.z] * 6
            cmd.points = [point]
            pub.publish(cmd)

        node.create_subscription(Path, '/ring/predicted', on_path, 100)
    ex = make_executor(executor, node.context)
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT / SIGTERM: the run is over
        pass
    except Exception:  # noqa: BLE001 - a signal can invalidate the context inside the wait set
        if rclpy.ok():  # ("context is not valid", as wavecomp_common.node_main): not a crash
            raise


def _drive(ticks: int, executor: str, roles: list[str], timeout_s: float) -> dict[str, Any]:
    """The driver: wait for the ring, then run ``ticks`` lockstep ticks; its figures."""
    import rclpy  # lazy: as above
    from builtin_interfaces.msg import Time  # lazy: as rclpy
    from geometry_msgs.msg import PoseStamped  # lazy: as rclpy
    from rosgraph_msgs.msg import Clock  # lazy: as rclpy
    from trajectory_msgs.msg import JointTrajectory  # lazy: as rclpy

    rclpy.init()
    node = rclpy.create_node('ring_driver')
    clock_pub = node.create_publisher(Clock, '/clock', 10)
    pose_pub = node.create_publisher(PoseStamped, '/ring/measured', 100)
    answered: list[int] = []
    node.create_subscription(
        JointTrajectory,
        '/ring/command',
        lambda m: answered.append(m.header.stamp.sec * NS + m.header.stamp.nanosec),
        100,
    )
    ex = make_executor(executor, node.context)
    ex.add_node(node)
    subs = {
        '/ring/measured': 'filter',
        '/ring/filtered': 'predictor',
        '/ring/predicted': 'controller',
    }
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:  # every link matched: no tick is lost
        ready = (
            all(
                any(i.node_name == f'ring_{role}' for i in node.get_subscriptions_info_by_topic(t))
                for t, role in subs.items()
            )
            and node.count_publishers('/ring/command') >= 1
        )
        if ready and ('recorder' not in roles or node.count_subscribers('/ring/command') >= 2):
            break
        ex.spin_once(timeout_sec=0.05)
    else:
        raise RuntimeError('the ring did not connect')
    time.sleep(0.5)

    def tick(k: int) -> None:
        t = k * DT_NS
        stamp = Time(sec=t // NS, nanosec=t % NS)
        clock_pub.publish(Clock(clock=stamp))
        msg = PoseStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = 'world'
        pose_pub.publish(msg)
        deadline = time.monotonic() + 5.0
        while t not in answered[-3:]:
            if time.monotonic() > deadline:
                raise RuntimeError(f'tick {k} not answered within 5 s')
            ex.spin_once(timeout_sec=0.05)

    for k in range(20):  # warm-up ticks (first callbacks are slow)
        tick(k)
    c0 = resource.getrusage(resource.RUSAGE_SELF)
    w0 = time.perf_counter()
    for k in range(20, 20 + ticks):
        tick(k)
    wall = time.perf_counter() - w0
    c1 = resource.getrusage(resource.RUSAGE_SELF)
    return {
        'wall_s': wall,
        'driver_cpu_s': (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime),
    }


def _proc_cpu_s(pid: int) -> float:
    """utime + stime of a live process [s] (from /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m wave_bringup.bench_ring', description=__doc__.split('\n')[0]
    )
    ap.add_argument('--executor', choices=EXECUTORS, default='events')
    ap.add_argument('--ticks', type=int, default=2000, help='timed lockstep ticks (default 2000)')
    ap.add_argument(
        '--no-clock', action='store_true', help='chain nodes without /clock (wall time)'
    )
    ap.add_argument('--recorder', action='store_true', help='add a raw subscriber to every topic')
    ap.add_argument('--role', choices=ROLES, help=argparse.SUPPRESS)  # a child process
    ap.add_argument('--json', help='also write the figures to this file')
    args = ap.parse_args(argv)
    if args.role:
        _node(args.role, args.executor, not args.no_clock)
        return 0
    if args.ticks < 1:
        ap.error('--ticks must be >= 1')
    from wavecomp_common.domain import lease_domain  # lazy: the driver only
    from wavecomp_common.ros_env import run_environment  # lazy: the driver only

    roles = [r for r in ROLES if r != 'recorder' or args.recorder]
    with lease_domain() as lease:
        env = run_environment(lease.domain_id, 'LOCALHOST')
        os.environ.update(env)
        cmd = [sys.executable, '-m', 'wave_bringup.bench_ring', '--executor', args.executor]
        cmd += ['--no-clock'] if args.no_clock else []
        procs = [
            subprocess.Popen([*cmd, '--role', r], env=env, stdin=subprocess.DEVNULL) for r in roles
        ]
        try:
            cpu0 = [_proc_cpu_s(p.pid) for p in procs]
            res = _drive(args.ticks, args.executor, roles, timeout_s=60.0)
            cpu = sum(_proc_cpu_s(p.pid) - c for p, c in zip(procs, cpu0)) + res['driver_cpu_s']
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    p.kill()
    rate = args.ticks / res['wall_s']
    out = {
        'executor': args.executor,
        'clock': not args.no_clock,
        'recorder': args.recorder,
        'processes': len(roles) + 1,
        'ticks': args.ticks,
        'ticks_per_s': rate,
        'real_time_factor_50hz': rate * DT_NS / NS,
        'cpu_ms_per_tick': 1e3 * cpu / args.ticks,
    }
    print(
        f"ring [{args.executor}{', /clock' if out['clock'] else ''}{', recorder' if args.recorder else ''}]: "
        f"{out['processes']} processes, {rate:.0f} ticks/s = {out['real_time_factor_50hz']:.1f}x real time "
        f"at 50 Hz, {out['cpu_ms_per_tick']:.2f} ms CPU per tick (all processes)"
    )
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
