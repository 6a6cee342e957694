"""Multi-process orchestrator: one OS process per node, a private DDS domain, a run directory.

Life of a run (``wavecomp run``):

1. the config is validated (before any process starts) and ``runs/<run_id>/`` is created with
   ``config.yaml`` (resolved; ``_resolved.lead_time`` says which delays are applied as configured
   and which are rounded, see :func:`lead_time_budget`), ``params/<node>.yaml`` (ROS params files)
   and ``logs/<node>.log``;
2. every node is started as ``python -m <module> --ros-args --params-file …`` with a leased
   ``ROS_DOMAIN_ID``, localhost-only discovery and ``use_sim_time`` (all but the simulator);
3. a monitor node (same domain) waits until every node is seen and every contract topic has its
   publisher and subscribers matched, then calls ``/wave_sim/start``;
4. the monitor follows /clock and /diagnostics until the simulator reports ``finished``; a node
   that dies is detected within 0.1 s of wall time and ends the run with its last log lines;
5. nodes are stopped in data-flow order with SIGINT, then SIGTERM, then SIGKILL; exit codes are
   collected; the metrics are computed from the bag and written to ``metrics.json``.

While it follows the run the orchestrator trusts nothing it did not start (docs/security.md): a
second publisher on a contract topic, a /clock that jumps, sim time that stops advancing
(``run.stall_timeout_s``), a node stopped by SIGSTOP or silent on /diagnostics
(``run.heartbeat_timeout_s``) each end the run with exit 1 and a one-line cause. SIGINT, SIGTERM
and SIGHUP end it in order (:mod:`wave_bringup.stop`). Every node holds the read end of a lifeline
pipe and the domain lease's descriptor: if the orchestrator is killed, the nodes stop on their own
(wavecomp_common.node_main) and the domain is leased until the last of them has exited.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any

import yaml

from wave_bringup import stop as stop_request
from wave_bringup.config import ExperimentConfig, config_dict, config_hash
from wave_bringup.graph import (
    LIVE_ROLE,
    SETTLE_S,
    STOP_ORDER,
    UNKNOWN_NODE,
    LiveView,
    NodeSpec,
    expected_publishers,
    lead_time_parts,
    node_specs,
)
from wavecomp_common.domain import DomainLease, lease_domain
from wavecomp_common.guard import start_guard
from wavecomp_common.node_main import PARENT_FD_ENV
from wavecomp_common.ros_env import RMW, run_environment
from wavecomp_common.spin import EXECUTOR_ENV

#: wall period of the usage.csv samples (CPU, RSS per node) [s]
USAGE_PERIOD_S = 10.0
#: nodes that may be restarted (run.restart_dead_nodes): they hold no state the plant depends on
#: and re-initialise from fresh data. Not the controller (its limiter state is what keeps the next
#: command within the speed/acceleration limits of the last one), the simulator or the recorder.
RESTARTABLE = ('hinf_filter', 'predictor')
#: wall period of the graph checks (publishers per topic, stopped processes) [s]; a stranger that
#: comes and goes between two checks is not seen (the range checks still hold, docs/security.md)
CHECK_PERIOD_S = 0.1
#: how long a publisher of a participant not known to be the run's may stay unnamed (UNKNOWN_NODE)
#: before it counts as a rogue [s of wall time]; every unnamed episode gets its own grace
UNNAMED_GRACE_S = 2.0
#: a /clock step larger than this, or any step back, is a clock jump [s of sim time]
CLOCK_JUMP_S = 1.0
#: a run id is one path component: letters, digits, '.', '_', '-', not starting with '.'
RUN_ID_RE = re.compile(r'[A-Za-z0-9_-][A-Za-z0-9._-]{0,199}')


class OrchestratorError(RuntimeError):
    """A run could not start, a node died, or a node would not stop."""


class RunRefused(OrchestratorError):
    """The run was refused before anything started (exit 2): nothing of it was written."""


class RunInterrupted(OrchestratorError):
    """SIGINT, SIGTERM or SIGHUP asked the run to stop (``signum``; exit code 128 + signum)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f'interrupted by {signal.Signals(signum).name}')


def check_run_id(run_id: str) -> str:
    """``run_id`` if it is a single safe path component; OrchestratorError naming it otherwise."""
    if not RUN_ID_RE.fullmatch(run_id):
        msg = (
            f'--run-id {run_id!r}: must be one directory name (letters, digits, ".", "_", "-"; '
            'no "/" or "..", not starting with "."; at most 200 characters)'
        )
        raise OrchestratorError(msg)
    return run_id


@dataclasses.dataclass
class NodeProcess:
    """A started node process and its log."""

    spec: NodeSpec
    proc: subprocess.Popen[bytes]
    log_path: Path
    log_file: IO[bytes]
    returncode: int | None = None
    signal_used: str = ''

    def tail(self, n: int = 15) -> str:
        """Last ``n`` lines of the node's log."""
        try:
            lines = self.log_path.read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(lines[-n:])


def ros_env(domain_id: int, discovery_range: str = 'LOCALHOST') -> dict[str, str]:
    """Environment of a node process (wavecomp_common.ros_env.run_environment)."""
    return run_environment(domain_id, discovery_range)


#: environment variables that change Fast DDS discovery or transport (XML profiles, a discovery
#: server, the legacy localhost switch): recorded in metrics.json when set
DDS_ENV = (
    'FASTDDS_DEFAULT_PROFILES_FILE',
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'RMW_FASTRTPS_USE_QOS_FROM_XML',
    'ROS_DISCOVERY_SERVER',
    'ROS_SUPER_CLIENT',
    'ROS_LOCALHOST_ONLY',
    'FASTDDS_BUILTIN_TRANSPORTS',
)


def discovery_record(cfg: ExperimentConfig, extra_env: dict[str, str]) -> dict[str, Any]:
    """What the run's discovery is (metrics.json ``discovery``), and what it overrode."""
    user = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    peers = extra_env.get('ROS_STATIC_PEERS', os.environ.get('ROS_STATIC_PEERS', ''))
    out: dict[str, Any] = {
        'range': extra_env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', cfg.run.discovery_range),
        'static_peers': peers,
        'rmw': RMW,
    }
    if user and user != out['range']:
        out['environment_range_ignored'] = user
    for key in (
        DDS_ENV
    ):  # what else shapes discovery and transport: the run is not reproducible without it
        value = extra_env.get(key, os.environ.get(key))
        if value:
            out.setdefault('environment', {})[key] = value
    return out


def check_launch_prefix(prefix: dict[str, list[str]]) -> dict[str, list[str]]:
    """Validate ``{role: argv prefix}``: known roles, non-empty argv."""
    roles = set(STOP_ORDER)
    for role, argv in prefix.items():
        if role not in roles:
            msg = f'launch prefix: unknown node role {role!r}; allowed: {", ".join(sorted(roles))}'
            raise OrchestratorError(msg)
        if not argv or not all(isinstance(a, str) and a for a in argv):
            msg = f'launch prefix for {role}: expected a command such as "ip netns exec host_a", got {argv!r}'
            raise OrchestratorError(msg)
        if shutil.which(argv[0]) is None:
            msg = f'launch prefix for {role}: {argv[0]!r} is not an executable command (PATH searched)'
            raise OrchestratorError(msg)
    return {r: list(a) for r, a in prefix.items()}


def make_run_id(cfg: ExperimentConfig) -> str:
    """``YYYYmmdd-HHMMSS_<predictor>_<sea>_s<seed>`` (unique per second and settings)."""
    now = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    return f'{now}_{cfg.run.predictor}_{cfg.sea.preset}_s{cfg.run.seed}'


def lead_time_budget(cfg: ExperimentConfig) -> dict[str, Any]:
    """The lead-time budget of a run: configured against applied delays, and every rounding stated.

    ``applied_s`` is :func:`wave_bringup.graph.lead_time_parts` (what the simulator applies and the
    controller's lead time τ = their sum uses); ``configured_s`` the config's own values (the
    filter delay is derived from its design, so it is its own configured value); ``notes`` one line
    per part, saying how it is applied and by how much it was rounded. Goes into ``config.yaml``
    (``_resolved.lead_time``), ``metrics.json`` (``lead_time``) and the log at start.
    """
    applied = lead_time_parts(cfg)
    configured = {
        'actuator_delay_s': cfg.actuator.delay_s,
        'actuator_lag_s': cfg.actuator.lag_s,
        'sensor_delay_s': cfg.sensor.delay_s,
        'filter_delay_s': applied['filter_delay_s'],
    }
    step_ms = 1e3 / cfg.world.physics_hz
    how = {
        'actuator_delay_s': (
            'actuator.delay_s',
            f'in whole physics steps of {step_ms:g} ms '
            f'({round(applied["actuator_delay_s"] * cfg.world.physics_hz)} steps)',
        ),
        'actuator_lag_s': (
            'actuator.lag_s',
            'exactly (first-order lag solved over each physics step)',
        ),
        'sensor_delay_s': (
            'sensor.delay_s',
            f'exactly (the true deck interpolated between {step_ms:g} ms physics samples)',
        ),
        'filter_delay_s': ('filter delay', 'from the filter design (0 when bypassed)'),
    }
    notes = []
    for key, (name, text) in how.items():
        diff = applied[key] - configured[key]
        line = f'{name} {configured[key]:.6g} s applied as {applied[key]:.6g} s, {text}'
        notes.append(line + (f': rounded by {diff * 1e3:+.4g} ms' if abs(diff) > 1e-12 else ''))
    return {
        'configured_s': configured,
        'applied_s': applied,
        'rounded': sorted(k for k in applied if abs(applied[k] - configured[k]) > 1e-12),
        'lead_time_s': sum(applied.values()),
        'notes': notes,
    }


class _QuotedStrings(yaml.SafeDumper):
    """Strings that are not plain words single-quoted: rcl's YAML reads a plain ``y``, ``no`` or
    ``1e3`` as a bool or a double (a run id 'y' made the recorder's bag_name a bool, and the
    recorder die). Parameter names (letters, digits, '_', '.') stay plain."""


_PLAIN_WORD = re.compile(r'[A-Za-z_][A-Za-z0-9_.]*')
_YAML11_BOOLS = {'y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false', 'null', '~'}


def _looks_numeric(value: str) -> bool:
    try:
        float(value)  # 'nan', 'inf', '1e3' (what strtod would read as a double)
    except ValueError:
        return False
    return True


def _represent_str(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    plain = (
        _PLAIN_WORD.fullmatch(value)
        and value.lower() not in _YAML11_BOOLS
        and not _looks_numeric(value)
    )
    return dumper.represent_scalar('tag:yaml.org,2002:str', value, style=None if plain else "'")


_QuotedStrings.add_representer(str, _represent_str)


def node_command(spec: NodeSpec, params_file: Path) -> list[str]:
    """argv of a node process: ``python -m module args --ros-args --params-file F``, or for an
    external node (``spec.command``) its command, the same ROS arguments and ``-r __node:=NAME``."""
    if spec.command:
        return [*spec.command, '--ros-args', '--params-file', str(params_file), '-r',
                f'__node:={spec.node_name}']  # fmt: skip
    return [sys.executable, '-m', spec.module, *spec.args, '--ros-args', '--params-file',
            str(params_file)]  # fmt: skip


def write_params_file(path: Path, spec: NodeSpec) -> None:
    """The ROS params file of ``spec``'s node (its parameters and ``use_sim_time``)."""
    _params_file(path, spec.node_name, spec)


def _params_file(path: Path, node_name: str, spec: NodeSpec) -> None:
    params = dict(spec.params)
    params['use_sim_time'] = spec.use_sim_time
    text = yaml.dump(
        {node_name: {'ros__parameters': params}}, Dumper=_QuotedStrings, sort_keys=False
    )
    path.write_text(text)


class Orchestrator:
    """Starts, monitors and stops the node graph of one run."""

    def __init__(
        self,
        cfg: ExperimentConfig,
        out_dir: Path,
        run_id: str | None = None,
        domain: DomainLease | None = None,
        progress: bool = True,
        extra_env: dict[str, str] | None = None,
        launch_prefix: dict[str, list[str]] | None = None,
        live: LiveView | None = None,
    ) -> None:
        self.launch_prefix = check_launch_prefix(launch_prefix or {})  # before leasing a domain
        self.cfg = cfg
        #: the live view to start beside the graph (``--live``), or None
        self.live = live
        #: the live view's address once it listens ({'url', 'host', 'port'}), from live.json
        self.live_address: dict[str, Any] | None = None
        self.run_id = check_run_id(run_id) if run_id is not None else make_run_id(cfg)
        self.run_dir = Path(out_dir) / self.run_id
        self.renamed_from: str | None = None
        self.owns_run_dir = False
        if self.run_dir.exists():  # runs never overwrite runs: refused before a domain is leased
            if run_id is not None:
                msg = (
                    f'run directory {self.run_dir} exists: choose another --run-id '
                    '(a run never overwrites another)'
                )
                raise OrchestratorError(msg)
            self.renamed_from = self.run_id
            n = 2
            while (Path(out_dir) / f'{self.renamed_from}_{n}').exists():
                n += 1
            self.run_id = f'{self.renamed_from}_{n}'
            self.run_dir = Path(out_dir) / self.run_id
        self.domain = domain or lease_domain()
        self.progress = progress
        self.extra_env = extra_env or {}
        self.procs: dict[str, NodeProcess] = {}
        #: every node process started in this run, restarts and killed ones included
        self.started_pids: set[int] = set()
        #: exit codes of nodes the run went on without (a dead live view), by role
        self.gone_exit_codes: dict[str, int | None] = {}
        #: lifeline guards of the external nodes (wavecomp_common.guard), by role
        self.guards: dict[str, subprocess.Popen[bytes]] = {}
        self.result: dict[str, Any] = {}
        self.fault: str | None = None
        self._t_follow = time.monotonic()
        self._lifeline: tuple[int, int] | None = None  # (read, write) ends, see start_node
        self.discovery = discovery_record(cfg, self.extra_env)

    # ---- set-up --------------------------------------------------------------------------
    def prepare(self) -> list[NodeSpec]:
        """Create the run directory with the resolved config and one params file per node."""
        try:
            self.run_dir.mkdir(parents=True)
        except FileExistsError:
            msg = f'run directory {self.run_dir} appeared before the run started: not overwritten'
            raise RunRefused(msg) from None
        self.owns_run_dir = True  # from here on, what is written there is this run's
        (self.run_dir / 'logs').mkdir()
        (self.run_dir / 'params').mkdir(exist_ok=True)
        resolved = config_dict(self.cfg)
        budget = lead_time_budget(self.cfg)
        resolved['_resolved'] = {
            'run_id': self.run_id,
            'config_hash': config_hash(self.cfg),
            'ros_domain_id': self.domain.domain_id,
            'lead_time_parts_s': budget['applied_s'],
            'lead_time': budget,
        }
        (self.run_dir / 'config.yaml').write_text(yaml.safe_dump(resolved, sort_keys=False))
        specs = node_specs(self.cfg, self.run_dir, self.run_id, live=self.live)
        for spec in specs:
            _params_file(self.run_dir / 'params' / f'{spec.role}.yaml', spec.node_name, spec)
        return specs

    def start_node(self, spec: NodeSpec) -> NodeProcess:
        log_path = self.run_dir / 'logs' / f'{spec.role}.log'
        log_file = open(log_path, 'ab')  # noqa: SIM115 - closed in stop()
        # a launch prefix (ROS launch's ``launch-prefix``) must exec the command in the same process
        # (``ip netns exec NS``, ``taskset -c 1``, ``nice``), so the pid signalled is the node's
        params_file = self.run_dir / 'params' / f'{spec.role}.yaml'
        cmd = [*self.launch_prefix.get(spec.role, []), *node_command(spec, params_file)]
        env = ros_env(self.domain.domain_id, self.cfg.run.discovery_range)
        env[EXECUTOR_ENV] = self.cfg.run.executor
        env.update(self.extra_env)
        if self._lifeline is None:
            self._lifeline = os.pipe()  # both ends close-on-exec; only the read end is passed on
        env[PARENT_FD_ENV] = str(self._lifeline[0])
        proc = subprocess.Popen(
            cmd,
            stdout=log_file,
            stderr=subprocess.STDOUT,
            env=env,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            # the lifeline's read end (EOF = orchestrator gone) and the domain lease (held
            # until the last process of the run exits)
            pass_fds=(self._lifeline[0], self.domain.fileno()),
        )
        if spec.command:  # an external node cannot watch the lifeline itself: a guard does
            self.guards[spec.role] = start_guard(proc.pid, self._lifeline[0], str(params_file), env)
        np_ = NodeProcess(spec, proc, log_path, log_file)
        self.procs[spec.role] = np_
        self.started_pids.add(proc.pid)
        return np_

    # ---- the run -------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Run the experiment end to end; returns the result summary (also in metrics.json)."""
        from wave_bringup.monitor import GraphMonitor  # lazy: rclpy only while a run is followed

        self._check_stop()  # a signal during the imports: nothing is started
        specs = self.prepare()
        t_wall0 = time.monotonic()
        # the orchestrator's own node discovers like the run's nodes, whatever the shell says
        os.environ['RMW_IMPLEMENTATION'] = RMW
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = self.discovery['range']
        monitor = GraphMonitor(self.domain.domain_id, self.cfg.run.executor)
        self._specs = specs
        try:
            for spec in specs:
                self.start_node(spec)
            self._wait_graph(monitor, specs)
            self._check_stop()
            t_start = time.monotonic()
            monitor.start_sim(timeout_s=10.0)
            self._follow(monitor)
            wall = time.monotonic() - t_start
            self.result['wall_time_s'] = wall
            self.result['startup_wall_s'] = t_start - t_wall0
        finally:
            self.result['sim_stats'] = monitor.sim_stats
            self.result['predictor_status'] = next(
                (v for k, v in monitor.node_status.items() if k.lstrip('/') == 'wave_predictor'), {}
            )
            self.result['sim_time_s'] = monitor.sim_time_s
            monitor.close()
            self.stop()
        self.result['exit_codes'] = {
            **self.gone_exit_codes,
            **{r: p.returncode for r, p in self.procs.items()},
        }
        return self.result

    def _check_alive(self, sim_time_s: float | None = None) -> None:
        for role, p in list(self.procs.items()):
            code = p.proc.poll()
            if code is not None:
                p.returncode = code
                if sim_time_s is not None and self._restart(role, p, code, sim_time_s):
                    continue
                if role == LIVE_ROLE and sim_time_s is not None:
                    self._live_died(p, code, sim_time_s)
                    continue
                self.fault = f'node {role} died with exit code {code}' + _death_cause(p.tail(5))
                self.result['fault_detected_monotonic'] = time.monotonic()
                msg = f'{self.fault}; last log lines ({p.log_path}):\n{p.tail()}'
                raise OrchestratorError(msg)

    def _live_died(
        self, p: NodeProcess, code: int | None, sim_time_s: float, why: str = ''
    ) -> None:
        """The live view died (or was stopped by :meth:`_drop_live`) during the run: it is only a
        viewer, so the run goes on without it (said on stderr and in ``result['live_view_died']``,
        its exit code kept); before tick 0 a dead live view fails the start instead."""
        p.log_file.close()
        del self.procs[LIVE_ROLE]
        self.gone_exit_codes[LIVE_ROLE] = code
        self.result['live_view_died'] = {'exit_code': code, 'sim_time_s': sim_time_s}
        cause = why or _death_cause(p.tail(5)).lstrip(': ') or f'see {p.log_path}'
        print(
            f'wavecomp: warning: the live view died with exit code {code} at t={sim_time_s:.2f} s '
            f'({cause}); the run goes on without it',
            file=sys.stderr,
            flush=True,
        )

    def _drop_live(self, why: str, sim_time_s: float) -> None:
        """A live view that is stopped or silent is killed, and the run goes on without it."""
        p = self.procs[LIVE_ROLE]
        self._signal(p, signal.SIGKILL, 'SIGKILL')
        self._wait(p, 3.0)
        p.returncode = p.proc.poll()
        self._live_died(p, p.returncode, sim_time_s, f'{why}: killed')

    def _read_live_address(self) -> None:
        """Pick up the live view's address (live.json, written once it listens) and say it."""
        if self.live is None or self.live_address is not None:
            return
        try:
            self.live_address = json.loads((self.run_dir / 'live.json').read_text())
        except (OSError, ValueError):
            return
        url = self.live_address['url']
        self.result['live_url'] = url
        # asked for with --live: said even without a progress bar
        print(
            f'wavecomp: live view on {url}: in Foxglove or Lichtblick, Open connection -> '
            f'Foxglove WebSocket -> {url} (layout: docs/foxglove/wavecomp_live.json)',
            file=sys.stderr,
            flush=True,
        )

    def _restart(self, role: str, p: NodeProcess, code: int, sim_time_s: float) -> bool:
        """Restart a dead node if the config allows it (counted in result['restarts'])."""
        run = self.cfg.run
        done = [r for r in self.result.get('restarts', []) if r['role'] == role]
        if not run.restart_dead_nodes or role not in RESTARTABLE or len(done) >= run.max_restarts:
            return False
        p.log_file.close()
        entry = {
            'role': role,
            'exit_code': code,
            'sim_time_s': sim_time_s,
            'detected_monotonic': time.monotonic(),
        }
        self.result.setdefault('restarts', []).append(entry)
        with open(p.log_path, 'ab') as f:
            f.write(
                f'--- wavecomp: {role} died with exit code {code} at sim time {sim_time_s:.2f} s; '
                f'restart {len(done) + 1} of at most {run.max_restarts}\n'.encode()
            )
        if self.progress:
            print(
                f'wavecomp: {role} died with exit code {code} at t={sim_time_s:.2f} s: restarting '
                f'({len(done) + 1}/{run.max_restarts})',
                file=sys.stderr,
                flush=True,
            )
        self.start_node(p.spec)
        return True

    def _wait_graph(self, monitor: Any, specs: list[NodeSpec]) -> None:
        """Until every node is seen and every contract subscription exists, twice SETTLE_S apart.

        Endpoints appear in the graph a few ms before their DDS writer/reader pairs have matched;
        a tick published in between is lost (seen: tick 0 unanswered, a deadline miss, and two
        runs of one seed no longer equal). The settle period covers that matching.
        """
        names = {s.node_name for s in specs}
        deadline = time.monotonic() + self.cfg.run.startup_timeout_s
        up_since: float | None = None
        while True:
            self._check_alive()
            self._check_stop()
            self._read_live_address()
            missing = monitor.missing(self.cfg, names)
            if self.live is not None and self.live_address is None:
                missing.append('live view listening')
            if missing:
                up_since = None
            elif up_since is None:
                up_since = time.monotonic()
            elif time.monotonic() - up_since >= SETTLE_S:
                return
            if time.monotonic() > deadline:
                msg = f'graph not up after {self.cfg.run.startup_timeout_s} s: missing {", ".join(missing)}'
                raise OrchestratorError(msg)
            monitor.spin(0.1)

    def _check_stop(self) -> None:
        """RunInterrupted if a stop signal arrived (wave_bringup.stop)."""
        signum = stop_request.requested()
        if signum is not None:
            self.result['interrupted'] = signal.Signals(signum).name
            raise RunInterrupted(signum)

    def _fail(self, cause: str) -> None:
        """End the run with ``cause`` (one line) as its fault."""
        self.fault = cause
        self.result['fault_detected_monotonic'] = time.monotonic()
        raise OrchestratorError(cause)

    def _check_finish(self, monitor: Any) -> None:
        """A 'finished' status is believed only from the real simulator at the run's end: the graph
        is checked once more (a stranger on /diagnostics is a rogue publisher), and /clock must
        have reached the duration (a forged status cannot end the run early with exit 0)."""
        self._next_check = 0.0
        self._check_graph(monitor, monitor.sim_time_s)
        end_s = self.cfg.run.duration_s - 1.5 / self.cfg.run.control_rate_hz
        if self.cfg.run.duration_s > 0 and monitor.clock_time_s < end_s:
            self._fail(
                f"'finished' reported on /diagnostics at /clock {monitor.clock_time_s:.3f} s, before "
                f'the run\'s {self.cfg.run.duration_s:g} s: a forged wave_sim status'
            )

    def _init_checks(self, sim_time_s: float, specs: list[NodeSpec] | None = None) -> None:
        """Reset the watchdogs of :meth:`_check_graph` (at the start of following the run)."""
        if specs is not None:
            self._specs = specs
        self._t_follow = time.monotonic()
        self._follow_start = (self._t_follow, sim_time_s)
        self._progress = (self._t_follow, sim_time_s)
        self._next_check = 0.0
        self._stopped_since: dict[str, float] = {}
        self._unnamed_since: float | None = None

    def _check_graph(self, monitor: Any, sim_time_s: float) -> None:
        """Rogue publishers, /clock jumps, stopped or silent nodes, a stalled sim (see module doc)."""
        now = time.monotonic()
        if monitor.clock_fault:
            self._fail(monitor.clock_fault)
        if sim_time_s > self._progress[1] + 1e-9:
            self._progress = (now, sim_time_s)
        elif now - self._progress[0] > self.cfg.run.stall_timeout_s:
            self._fail(
                f'stalled: sim time has not advanced from {sim_time_s:.3f} s for '
                f'{now - self._progress[0]:.0f} s of wall time (run.stall_timeout_s '
                f'{self.cfg.run.stall_timeout_s:g})'
            )
        if now < self._next_check:
            return
        self._next_check = now + CHECK_PERIOD_S
        for role, p in list(self.procs.items()):
            state = _proc_state(p.proc.pid)
            if state in ('T', 't'):
                since = self._stopped_since.setdefault(role, now)
                if now - since >= 1.0 and role == LIVE_ROLE:
                    self._drop_live(f'stopped (state {state})', sim_time_s)
                elif now - since >= 1.0:
                    self._fail(
                        f'node {role} (pid {p.proc.pid}) is stopped (state {state}: SIGSTOP, '
                        'job control or a debugger) and does not answer'
                    )
            else:
                self._stopped_since.pop(role, None)
        for spec in self._specs:
            if spec.role == LIVE_ROLE and LIVE_ROLE not in self.procs:
                continue  # the live view died: the run went on without it (_live_died)
            seen = monitor.status_seen.get(spec.node_name, self._follow_start)
            period = float(spec.params.get('diagnostics_period_s', 1.0))
            if now - seen[0] > self.cfg.run.heartbeat_timeout_s and sim_time_s - seen[
                1
            ] > 3.0 * max(1.0, period):
                if spec.role == LIVE_ROLE:
                    self._drop_live(f'no /diagnostics for {now - seen[0]:.0f} s', sim_time_s)
                    continue
                self._fail(
                    f'node {spec.role} does not answer: no /diagnostics for {now - seen[0]:.0f} s '
                    f'of wall time while sim time went from {seen[1]:.1f} to {sim_time_s:.1f} s '
                    f'(run.heartbeat_timeout_s {self.cfg.run.heartbeat_timeout_s:g})'
                )
        if self.cfg.run.check_publishers:
            restarted = {r['role'] for r in self.result.get('restarts', [])}
            allow_dupes = {s.node_name for s in self._specs if s.role in restarted}
            rogue = monitor.rogue_publishers(
                # a killed live view's endpoints stay in the graph until its DDS lease expires
                expected_publishers(self.cfg, live=self.live is not None),
                allow_dupes,
                self.started_pids,
            )
            if rogue and all(UNKNOWN_NODE in line for line in rogue):
                # Endpoints of the run's own participants are told apart by the monitor; one left
                # unnamed is a participant it cannot place (another DDS vendor, or a process the
                # run did not start, whose node info may still be on its way): UNNAMED_GRACE_S each
                # episode.
                first = self._unnamed_since = self._unnamed_since or now
                if now - first < UNNAMED_GRACE_S:
                    rogue = []
            else:
                self._unnamed_since = None
            if rogue:
                self.result['rogue_publishers'] = rogue
                self._fail(
                    f'rogue publisher: {rogue[0]}'
                    + (f' (+{len(rogue) - 1} more)' if len(rogue) > 1 else '')
                )

    def _inject_kill(self, sim_time_s: float) -> None:
        """Process fault (``faults.kill_role``): SIGKILL that node once sim time reaches kill_at_s."""
        f = self.cfg.faults
        if not f.kill_role or 'fault_injected' in self.result or f.kill_role not in self.procs:
            return
        from wave_sim.faults import fault_times  # lazy: only with a process fault to inject

        at_s = fault_times(f, self.cfg.run.seed).kill
        if sim_time_s < at_s:
            return
        os.kill(self.procs[f.kill_role].proc.pid, signal.SIGKILL)
        self.result['fault_injected'] = {
            'kind': 'SIGKILL',
            'role': f.kill_role,
            'kill_at_s': at_s,
            'sim_time_s': sim_time_s,
            'monotonic': time.monotonic(),
        }

    def _sample_usage(self, sim_time_s: float) -> None:
        """Append one row per node to ``usage.csv``: wall and sim time, CPU time, RSS now and peak."""
        path = self.run_dir / 'usage.csv'
        new = not path.exists()
        wall = time.monotonic() - self._t_follow
        with open(path, 'a') as f:
            if new:
                f.write('wall_s,sim_s,role,cpu_s,rss_mib,peak_rss_mib\n')
            for role, u in self.process_usage().items():
                f.write(
                    f'{wall:.3f},{sim_time_s:.3f},{role},{u["cpu_s"]:.3f},{u["rss_mib"]:.2f},'
                    f'{u["peak_rss_mib"]:.2f}\n'
                )

    def _follow(self, monitor: Any) -> None:
        duration = self.cfg.run.duration_s
        bar = _progress(duration, self.progress)
        self._init_checks(monitor.sim_time_s)
        next_usage = 0.0
        try:
            last = 0.0
            while not monitor.finished:
                self._check_alive(monitor.sim_time_s)
                self._check_stop()
                self._check_graph(monitor, monitor.sim_time_s)
                self._inject_kill(monitor.sim_time_s)
                if time.monotonic() >= next_usage:  # memory/CPU timeline (long-run checks)
                    self._sample_usage(monitor.sim_time_s)
                    next_usage = time.monotonic() + USAGE_PERIOD_S
                monitor.spin(0.1)
                now = min(monitor.sim_time_s, self.cfg.run.duration_s)
                if bar is not None and now > last:
                    bar.update(now - last)
                    last = now
            self._check_finish(monitor)
        finally:
            if bar is not None:
                bar.close()

    # ---- shutdown ------------------------------------------------------------------------
    def process_usage(self) -> dict[str, dict[str, float]]:
        """CPU time [s], RSS and peak RSS [MiB] of every live node process (from /proc)."""
        out: dict[str, dict[str, float]] = {}
        tick = os.sysconf('SC_CLK_TCK')
        for role, p in self.procs.items():
            try:
                stat = Path(f'/proc/{p.proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
                status = Path(f'/proc/{p.proc.pid}/status').read_text()
            except OSError:
                continue
            kib = {
                line.split(':')[0]: int(line.split()[1])
                for line in status.splitlines()
                if line.startswith(('VmHWM:', 'VmRSS:'))
            }
            out[role] = {
                'cpu_s': (int(stat[11]) + int(stat[12])) / tick,
                'rss_mib': kib.get('VmRSS', 0) / 1024.0,
                'peak_rss_mib': kib.get('VmHWM', 0) / 1024.0,
            }
        return out

    def stop(self) -> None:
        """SIGINT each node in data-flow order (recorder last), then SIGTERM, then SIGKILL."""
        self.result['process_usage'] = self.process_usage()
        order = [r for r in STOP_ORDER if r in self.procs]
        for role in order:
            p = self.procs[role]
            if p.proc.poll() is None:
                self._signal(p, signal.SIGINT, 'SIGINT')
                if not self._wait(p, self.cfg.run.stop_timeout_s):
                    self._signal(p, signal.SIGTERM, 'SIGTERM')
                    if not self._wait(p, 3.0):
                        self._signal(p, signal.SIGKILL, 'SIGKILL')
                        self._wait(p, 3.0)
                        if role == 'recorder':
                            self.result['recorder_killed'] = True
            p.returncode = p.proc.poll()
            p.log_file.close()
        self._close_lifeline()
        self._reap_guards()
        rec = self.procs.get('recorder')
        if (
            rec is not None
            and rec.returncode not in (0, None)
            and not self.result.get('recorder_killed')
        ):
            from wave_bringup.bag.reader import (
                needs_recovery,  # lazy: only when the recorder was killed
            )

            try:
                self.result['recorder_killed'] = needs_recovery(self.run_dir)
            except Exception:  # noqa: BLE001 - no bag at all: nothing to recover either way
                self.result['recorder_killed'] = False

    @staticmethod
    def _signal(p: NodeProcess, sig: int, name: str) -> None:
        p.signal_used = name
        try:
            p.proc.send_signal(sig)
            if _proc_state(p.proc.pid) in ('T', 't'):
                p.proc.send_signal(signal.SIGCONT)  # a stopped node can only act on it running
        except ProcessLookupError:
            pass

    @staticmethod
    def _wait(p: NodeProcess, timeout: float) -> bool:
        try:
            p.proc.wait(timeout)
            return True
        except subprocess.TimeoutExpired:
            return False

    def _close_lifeline(self) -> None:
        """Close both ends of the lifeline pipe: a node still alive now sees its parent gone."""
        if self._lifeline is not None:
            for fd in self._lifeline:
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._lifeline = None

    def _reap_guards(self) -> None:
        """Wait for the guards: each exits once its node has (or stops it, the lifeline closed)."""
        for guard in self.guards.values():
            try:
                guard.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                guard.kill()
                guard.wait()
        self.guards.clear()

    def close(self) -> None:
        self._close_lifeline()
        self._reap_guards()
        self.domain.close()


def _death_cause(tail: str) -> str:
    """': no space left on device (ENOSPC)' if a node's last log lines say so, else ''."""
    return ': no space left on device (ENOSPC)' if 'ENOSPC' in tail else ''


def _proc_state(pid: int) -> str:
    """The one-letter state of ``pid`` from /proc (R, S, D, T, t, Z, …); '' if it is gone."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return ''


def _progress(total: float, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm  # lazy: only with a progress bar

    return tqdm(
        total=total,
        desc='run',
        mininterval=1.0,
        file=sys.stderr,
        bar_format='{l_bar}{bar}| {n:.0f}/{total:.0f} s sim [{elapsed}<{remaining}]',
    )


def save_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically: a temp file in the same directory, then a rename (a
    reader never sees half a file; a full disk leaves the previous file, not an empty one)."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    try:
        with open(tmp, 'w') as f:
            f.write(json.dumps(data, indent=2, sort_keys=True, default=float))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
