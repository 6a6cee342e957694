"""Transport-fault injection as a wrapper around a node (issue 9's faults, issue 17's rule: no
fault code inside a production node).

The orchestrator starts a node whose output must suffer transport faults as::

    python -m wave_bringup.fault_wrap --node hinf_filter.hinf_filter_node:HinfFilterNode \\
        --topic /deck/pose_filtered --ros-args --params-file …

The wrapper builds the node, declares :class:`TransportFaultConfig` on it (``fault.*``, supplied
by the orchestrator's params file), and replaces the ``publish`` of the node's publisher on
``--topic``: inside the window ``[start_s, start_s + duration_s)`` of the message's header stamp
(sim time) each message is delayed by ``delay_s`` of wall time (a slow callback) and dropped with
``drop_probability`` (``np.random.default_rng(seed)``). The node's ``diagnostics_values()`` gain
``fault_dropped_outputs`` and ``fault_delayed_callbacks``. The node itself knows nothing of it.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavecomp_common.config import param, validate
from wavecomp_common.node_main import run_node
from wavecomp_common.ros_params import declare_config
from wavecomp_common.time_utils import NS, stamp_to_ns

#: parameter prefix of the fault window on the wrapped node
FAULT_PREFIX = 'fault.'


@dataclass(frozen=True)
class TransportFaultConfig:
    """Injected transport faults on one output topic (issue 9; all off by default)."""

    drop_probability: float = param(
        0.0, 0.0, 1.0, '', 'probability an output inside the window is dropped'
    )
    delay_s: float = param(
        0.0, 0.0, 10.0, 's', 'wall-time delay of each callback inside the window (slow node)'
    )
    start_s: float = param(0.0, 0.0, 86400.0, 's', 'window start (message stamp, sim time)')
    duration_s: float = param(0.0, 0.0, 86400.0, 's', 'window length (0 = off)')
    seed: int = param(0, 0, 2**32 - 1, '', 'seed of the drop decisions (np.random.default_rng)')

    def __post_init__(self) -> None:
        validate(self)


class TransportFaults:
    """The fault window on one publisher of ``node`` (see the module docstring)."""

    def __init__(self, node: Any, topic: str) -> None:
        self.cfg = declare_config(node, TransportFaultConfig, FAULT_PREFIX)
        self.rng = np.random.default_rng(self.cfg.seed)
        self.dropped = 0
        self.delayed = 0
        name = topic if topic.startswith('/') else '/' + topic
        pubs = [p for p in node.publishers if p.topic_name == name]
        if len(pubs) != 1:
            msg = f'fault_wrap: node {node.get_name()!r} has {len(pubs)} publishers on {name}'
            raise LookupError(msg)
        self._publish = pubs[0].publish
        pubs[0].publish = self.publish  # the node's own calls now pass through the window
        values = node.diagnostics_values
        node.diagnostics_values = lambda: {
            **values(),
            'fault_dropped_outputs': self.dropped,
            'fault_delayed_callbacks': self.delayed,
        }

    def publish(self, msg: Any) -> None:
        f = self.cfg
        t_s = stamp_to_ns(msg.header.stamp) / NS
        if f.duration_s > 0 and f.start_s <= t_s < f.start_s + f.duration_s:
            if f.delay_s > 0:
                self.delayed += 1
                time.sleep(f.delay_s)
            if f.drop_probability > 0 and float(self.rng.uniform()) < f.drop_probability:
                self.dropped += 1
                return
        self._publish(msg)


def load_node_class(target: str) -> type:
    """``'package.module:ClassName'`` → the class."""
    module, _, name = target.partition(':')
    if not name:
        msg = f'fault_wrap: --node {target!r}: expected package.module:ClassName'
        raise ValueError(msg)
    return getattr(importlib.import_module(module), name)


def wrapped(node_cls: type, topic: str, **kwargs: Any) -> Any:
    """Construct ``node_cls(**kwargs)`` with the fault window on its ``topic`` publisher."""
    node = node_cls(**kwargs)
    node.transport_faults = TransportFaults(node, topic)
    return node


def factory(target: str, topic: str) -> Any:
    """A node factory (``**kwargs`` → wrapped node), for in-process construction."""
    return functools.partial(wrapped, load_node_class(target), topic)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own = argv[: argv.index('--ros-args')] if '--ros-args' in argv else argv
    p = argparse.ArgumentParser(
        prog='python -m wave_bringup.fault_wrap',
        description='Run a node with transport faults injected on one of its output topics.',
    )
    p.add_argument('--node', required=True, help='package.module:ClassName of the node')
    p.add_argument('--topic', required=True, help='the output topic whose messages suffer faults')
    args = p.parse_args(own)
    return run_node(factory(args.node, args.topic), [sys.argv[0], *argv])


if __name__ == '__main__':
    raise SystemExit(main())
