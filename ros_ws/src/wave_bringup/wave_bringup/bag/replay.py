"""Replay a bag: publish the recorded bytes on their topics with their QoS and timing.

``wavecomp replay BAG [--topics T ...] [--rate X] [--loop] [--clock] [--start S]
[--remap a:=b ...] [--domain-id N] [--wait-for-subscribers S] [--delay S] [--quiet]``
does what ``ros2 bag play`` does:

* each topic gets one publisher of its recorded type whose QoS is what the recorded publishers
  offered (reliability, durability, deadline, lifespan, liveliness, when they all agree; rclpy's
  default otherwise) with keep-last depth 1000 (discovery reports no depth);
* message ``i`` is published at ``wall_start + (log_time_i - log_time_first) / rate``;
* with ``--clock``, ``rosgraph_msgs/Clock`` is published on /clock with the log time of each
  message just before it (once per distinct time), and the bag's own /clock is not replayed
  (so consumers with ``use_sim_time`` see the recorded time base); without it, a recorded /clock
  is replayed as any other topic.

:func:`replay_bag` is the same for in-process use (pass a node or a context).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rosgraph_msgs.msg import Clock

from wavecomp_common.time_utils import ns_to_stamp

from .errors import BagError
from .msgdefs import message_class
from .qos import adapt_offer
from .reader import bag_info, read_messages

if TYPE_CHECKING:
    from rclpy.context import Context
    from rclpy.node import Node

CLOCK_TOPIC = '/clock'
#: extra wait after the publishers see their subscriptions (see _wait_for_subscribers)
SETTLE_S = 0.25


@dataclass(frozen=True)
class ReplayStats:
    """What one :func:`replay_bag` call published."""

    messages: int
    counts: Mapping[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    loops: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    skipped_topics: tuple[str, ...] = ()


def _absolute(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def parse_remaps(items: Iterable[str]) -> dict[str, str]:
    """``['a:=b', ...]`` -> ``{'/a': '/b'}``."""
    out: dict[str, str] = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            msg = f'remap {item!r} is not of the form from:=to'
            raise BagError(msg)
        out[_absolute(src)] = _absolute(dst)
    return out


def replay_bag(
    node_or_context: Node | Context,
    bag: str,
    *,
    topics: Iterable[str] | None = None,
    rate: float = 1.0,
    loop: bool = False,
    clock: bool = False,
    start_s: float = 0.0,
    remap: Mapping[str, str] | None = None,
    wait_for_subscribers_s: float = 0.0,
    delay_s: float = 0.0,
    depth: int = 1000,
    ready: Callable[[], bool] | None = None,
    progress: Callable[[float, float, int], None] | None = None,
    stop: threading.Event | None = None,
) -> ReplayStats:
    """Publish the messages of ``bag`` with their recorded timing (blocks until done).

    Args:
        node_or_context: node that owns the publishers, or a context to create one in (node
            name ``replay``; destroyed at the end).
        bag: bag directory or .mcap file.
        topics: replay only these topics (recorded names; default all).
        rate: playback speed factor (> 0; 2.0 is twice as fast).
        loop: start again at the end until ``stop`` is set.
        clock: publish /clock at the message times (and drop the recorded /clock).
        start_s: skip the first ``start_s`` seconds of the bag.
        remap: ``{recorded_topic: published_topic}``.
        wait_for_subscribers_s: wait up to this long until every publisher has a subscriber
            (then ``SETTLE_S`` more, for discovery to finish on the subscriber side).
        delay_s: then sleep this long before the first message.
        ready: if given, also wait (within ``wait_for_subscribers_s``) until ``ready()`` is true,
            e.g. until the subscriptions on the receiving side have matched the publishers
            (then no settle time is added).
        depth: keep-last depth of the publishers.
        progress: called about once per second with (bag seconds done, bag seconds total,
            messages published).
        stop: set it to end the replay early (e.g. from a signal handler).

    Raises:
        BagError: no such bag, an unreadable bag, or bad arguments.
    """
    from rclpy.node import Node as RosNode  # lazy: the bag package imports without rclpy

    from wavecomp_common.contract import CLOCK_QOS  # lazy: imports rclpy (as above)

    if not (rate > 0 and math.isfinite(rate)):
        msg = f'rate must be a finite number > 0, got {rate}'
        raise BagError(msg)
    for name, value in (
        ('start', start_s),
        ('delay', delay_s),
        ('wait-for-subscribers', wait_for_subscribers_s),
    ):
        if not (math.isfinite(value) and value >= 0):
            msg = f'{name} must be a finite number >= 0 s, got {value}'
            raise BagError(msg)
    info = bag_info(bag)
    remap = {_absolute(k): _absolute(v) for k, v in (remap or {}).items()}
    wanted = None if topics is None else {_absolute(t) for t in topics}
    if wanted is not None and (unknown := sorted(wanted - {t.name for t in info.topics})):
        msg = f'{bag}: no topic(s) {unknown}; the bag has {sorted(t.name for t in info.topics)}'
        raise BagError(msg)
    own_node = not isinstance(node_or_context, RosNode)
    node: RosNode = (
        RosNode('replay', context=node_or_context, start_parameter_services=False)
        if own_node
        else node_or_context
    )
    pubs: dict[str, Any] = {}
    skipped: list[str] = []
    clock_pub = None
    try:
        for t in info.topics:
            if (wanted is not None and t.name not in wanted) or (clock and t.name == CLOCK_TOPIC):
                continue
            try:
                cls = message_class(t.type)
            except BagError:
                skipped.append(t.name)
                node.get_logger().warning(f'not replaying {t.name}: type {t.type} not installed')
                continue
            qos = adapt_offer(t.offered_qos_profiles, default_depth=depth)
            pubs[t.name] = node.create_publisher(cls, remap.get(t.name, t.name), qos)
        if clock:
            clock_pub = node.create_publisher(Clock, remap.get(CLOCK_TOPIC, CLOCK_TOPIC), CLOCK_QOS)
        _wait_for_subscribers(
            [*pubs.values(), *([clock_pub] if clock_pub else [])],
            wait_for_subscribers_s,
            stop,
            ready,
        )
        if delay_s > 0:
            _sleep_until(time.perf_counter() + delay_s, stop)
        return _play(
            info, bag, pubs, clock_pub, rate, loop, start_s, progress, stop, tuple(skipped)
        )
    finally:
        for pub in pubs.values():
            node.destroy_publisher(pub)
        if clock_pub is not None:
            node.destroy_publisher(clock_pub)
        if own_node:
            node.destroy_node()


def _wait_for_subscribers(
    pubs: Sequence[Any],
    timeout_s: float,
    stop: threading.Event | None,
    ready: Callable[[], bool] | None = None,
) -> bool:
    """Wait until every publisher has a subscription, then ``SETTLE_S`` more; True if matched.

    A publisher counts a subscription when its side of discovery is done; the subscription may
    match the publisher a little later and would drop what it gets before (volatile QoS), so
    the replay gives discovery ``SETTLE_S`` to finish on the other side too, unless ``ready``
    tells when it has.
    """
    end = time.perf_counter() + timeout_s
    while timeout_s > 0 and time.perf_counter() < end and not (stop and stop.is_set()):
        if all(p.get_subscription_count() > 0 for p in pubs) and (ready is None or ready()):
            if ready is None:
                _sleep_until(time.perf_counter() + SETTLE_S, stop)
            return True
        time.sleep(0.01)
    return False


def _sleep_until(target: float, stop: threading.Event | None) -> bool:
    """Sleep until ``perf_counter() >= target``; False if ``stop`` was set meanwhile."""
    while True:
        left = target - time.perf_counter()
        if stop is not None and stop.is_set():
            return False
        if left <= 0:
            return True
        if stop is not None:
            stop.wait(min(left, 0.1))
        else:
            time.sleep(min(left, 0.1))


def _play(
    info: Any,
    bag: str,
    pubs: Mapping[str, Any],
    clock_pub: Any,
    rate: float,
    loop: bool,
    start_s: float,
    progress: Callable[[float, float, int], None] | None,
    stop: threading.Event | None,
    skipped: tuple[str, ...],
) -> ReplayStats:
    begin_ns = info.start_ns + int(round(start_s * 1e9))
    total_s = max(0.0, (info.end_ns - begin_ns) / 1e9)
    counts: dict[str, int] = {t: 0 for t in pubs}
    n_clock = loops = 0
    wall0 = time.perf_counter()
    while True:
        loops += 1
        first: int | None = None
        t_start = time.perf_counter()
        last_clock = -1
        next_progress = t_start
        for m in read_messages(bag, topics=sorted(pubs), start_ns=begin_ns):
            if first is None:  # the clock starts at the first message (reading it takes time)
                first = m.log_time
                t_start = next_progress = time.perf_counter()
            if not _sleep_until(t_start + (m.log_time - first) / 1e9 / rate, stop):
                return ReplayStats(
                    sum(counts.values()),
                    counts,
                    n_clock,
                    loops,
                    time.perf_counter() - wall0,
                    total_s,
                    skipped,
                )
            if clock_pub is not None and m.log_time != last_clock:
                msg = Clock()
                ns_to_stamp(m.log_time, msg.clock)
                clock_pub.publish(msg)
                last_clock = m.log_time
                n_clock += 1
            pubs[m.topic].publish(m.data)
            counts[m.topic] += 1
            if progress is not None and time.perf_counter() >= next_progress:
                progress((m.log_time - begin_ns) / 1e9, total_s, sum(counts.values()))
                next_progress += 1.0
        if progress is not None:
            progress(total_s, total_s, sum(counts.values()))
        if not loop or (stop is not None and stop.is_set()) or first is None:
            break
    return ReplayStats(
        sum(counts.values()), counts, n_clock, loops, time.perf_counter() - wall0, total_s, skipped
    )


def replay_main(argv: Sequence[str] | None = None) -> int:
    """``wavecomp replay BAG [--topics …] [--rate X] [--loop] [--clock] [--start S] [--remap a:=b]
    [--domain-id N] [--wait-for-subscribers S] [--delay S] [--quiet]``.

    Exit code 0 ok; 2 refused (one line on stderr naming the bag and the reason: no bag there, an
    empty, garbage or damaged file, bad arguments), checked before ROS is started."""
    parser = argparse.ArgumentParser(
        prog='wavecomp replay', description='Publish a recorded bag (like ros2 bag play).'
    )
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    parser.add_argument('--loop', action='store_true', help='replay again and again')
    parser.add_argument(
        '--clock', action='store_true', help='publish /clock at the recorded message times'
    )
    parser.add_argument(
        '--start', type=float, default=0.0, metavar='S', help='skip the first S seconds of the bag'
    )
    parser.add_argument(
        '--remap', nargs='+', default=[], metavar='FROM:=TO', help='publish topic FROM as TO'
    )
    parser.add_argument(
        '--domain-id', type=int, metavar='N', help='ROS domain id (default: $ROS_DOMAIN_ID)'
    )
    parser.add_argument(
        '--wait-for-subscribers',
        type=float,
        default=0.0,
        metavar='S',
        help='wait up to S seconds until every topic has a subscriber',
    )
    parser.add_argument(
        '--delay',
        type=float,
        default=0.0,
        metavar='S',
        help='sleep S seconds before the first message (discovery)',
    )
    parser.add_argument(
        '--live',
        nargs='?',
        type=int,
        const=8765,
        metavar='PORT',
        help='also serve the replay to Foxglove / Lichtblick (Foxglove WebSocket) on PORT '
        '(default 8765; 0: any free port); connect, then it plays (give --delay S for time to '
        'connect, or --loop). The scene uses the geometry of the run\'s config.yaml (docs/live.md)',
    )
    parser.add_argument(
        '--live-host',
        metavar='HOST',
        help='address the live view listens on (default 127.0.0.1; 0.0.0.0 exposes it, '
        'without authentication); implies --live',
    )
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    from wave_bringup.graph import LiveView, live_flag_argv  # lazy: --help stays light

    args = parser.parse_args(live_flag_argv(list(sys.argv[1:] if argv is None else argv)))
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'--domain-id must be in [0, 232], got {args.domain_id}')
    try:
        bag_info(args.bag)  # a missing, empty, garbage or damaged bag: refused before ROS starts
    except BagError as exc:
        print(f'wavecomp replay: error: {exc}', file=sys.stderr)
        return 2

    try:
        view = LiveView.from_args(args.live, args.live_host)
    except ValueError as exc:
        parser.error(str(exc))
    live = None
    if view is not None:
        live = _start_live(view, args.bag, args.domain_id)
        if live is None:
            return 2

    import rclpy  # lazy: rclpy (as above), and only after the bag has been checked
    from rclpy.context import Context  # lazy: rclpy (as above)
    from rclpy.signals import SignalHandlerOptions  # lazy: rclpy (as above)

    stop = threading.Event()

    def progress(done: float, total: float, n: int) -> None:
        if not args.quiet:
            print(
                f'\r[replay] {done:8.2f} / {total:.2f} s  {n} messages',
                end='',
                file=sys.stderr,
                flush=True,
            )

    ctx = Context()
    kwargs: dict[str, Any] = {'context': ctx, 'signal_handler_options': SignalHandlerOptions.NO}
    if args.domain_id is not None:
        kwargs['domain_id'] = args.domain_id
    rclpy.init(**kwargs)
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stats = replay_bag(
            ctx,
            args.bag,
            topics=args.topics,
            rate=args.rate,
            loop=args.loop,
            clock=args.clock,
            start_s=args.start,
            remap=parse_remaps(args.remap),
            wait_for_subscribers_s=args.wait_for_subscribers,
            delay_s=args.delay,
            progress=None if args.quiet else progress,
            stop=stop,
        )
    except BagError as exc:
        if not args.quiet:
            print(file=sys.stderr)  # end the progress line
        print(f'wavecomp replay: error: {exc}', file=sys.stderr)
        return 2
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        rclpy.try_shutdown(context=ctx)
        if live is not None:
            live.stop()
    if not args.quiet:
        print(file=sys.stderr)
    print(
        f'replayed {stats.messages} messages on {len(stats.counts)} topics in '
        f'{stats.wall_s:.2f} s wall ({stats.bag_s:.2f} s of bag, rate {args.rate}, '
        f'{stats.loops} pass(es)'
        + (f', {stats.clock_messages} /clock' if args.clock else '')
        + ')'
        + ('; interrupted' if stop.is_set() else '')
    )
    return 0


def _start_live(view: Any, bag: str, domain_id: int | None) -> Any:
    """The live view process of ``replay --live`` once it listens (None: it did not start, said
    on stderr)."""
    import tempfile  # lazy: only with --live

    from wave_bringup.live_node import LiveProcess  # lazy: rclpy, SDK
    from wave_bringup.live_view import geometry_of_run  # lazy: as above
    from wavecomp_common.config import ConfigError  # lazy: as above

    env = {'ROS_DOMAIN_ID': str(domain_id)} if domain_id is not None else {}
    workdir = Path(tempfile.mkdtemp(prefix='wavecomp_live_'))
    live = LiveProcess(view.host, view.port, workdir, geometry_of_run(bag), env, owns_workdir=True)
    try:
        url = live.wait_listening()
    except ConfigError as exc:
        print(f'wavecomp replay: error: {exc}', file=sys.stderr)
        return None
    if view.warning():
        print(f'wavecomp replay: {view.warning()}', file=sys.stderr)
    print(
        f'wavecomp replay: live view on {url}: in Foxglove or Lichtblick, Open connection -> '
        f'Foxglove WebSocket -> {url}',
        file=sys.stderr,
        flush=True,
    )
    return live


if __name__ == '__main__':
    sys.exit(replay_main())
