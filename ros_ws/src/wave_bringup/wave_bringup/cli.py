"""``wavecomp``: run, record, replay and score wave-compensation experiments.

Sub-commands::

    wavecomp run [--config FILE] [--sea-state NAME] [--predictor NAME] [--duration S] [--seed N]
                 [--mode lockstep|realtime] [--scenario sea|step] [--out DIR] [--set key=value ...]
    wavecomp bench [--duration S] [--json OUT]
    wavecomp predict-eval --input FILE.csv|BAG --predictor a,b,c --horizons 0.25,0.5,1,2
    wavecomp bag info|recover BAG
    wavecomp replay BAG [--topics …] [--rate X] [--loop] [--clock] [--start S] [--remap a:=b]
    wavecomp replay-predict BAG --predictors fft_kalman,ar,persistence
    wavecomp config [--config FILE]       print the resolved configuration
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import importlib
import os
import shlex
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

from wave_bringup.stop import stop_on_signals
from wavecomp_common.config import ConfigError, annotated_yaml, describe
from wavecomp_common.ros_env import apply_ros_defaults

DESCRIPTION = """\
wavecomp co-simulates an active wave-compensation platform for shipborne UAV landing: a ship in
irregular seas (wave_sim, PyBullet), an H-infinity filter, a deck-motion predictor and a Stewart
platform controller, each a ROS 2 node in its own process, in lockstep with the simulator's clock.
Every run writes runs/<run_id>/ with the resolved config, one log per node, an MCAP bag and
metrics.json."""


def _ros_defaults() -> None:
    # The pip ROS wheels leave the ROS variables unset; a run and its child processes need them.

    apply_ros_defaults()


def _shown(text: str, limit: int = 60) -> str:
    """``text`` for a message, cut to ``limit`` characters (a 100 000-digit value is not echoed)."""
    return text if len(text) <= limit else f'{text[: limit - 3]}... ({len(text)} characters)'


def _parse_set(items: list[str]) -> dict[str, Any]:
    """``section.key=value`` items → nested mapping (values parsed as YAML, as in a config file).

    Raises:
        ConfigError: an item without ``=``, a value that is not valid YAML (or an integer of more
            than ``MAX_INT_DIGITS`` digits), or two items that set a key and a key below it.
    """
    from wave_bringup.config import (  # lazy: CLI startup (the config pulls every package)
        parse_yaml,
        yaml_problem,
    )

    out: dict[str, Any] = {}
    for item in items:
        if '=' not in item:
            raise ConfigError(f'--set expects section.key=value, got {_shown(item)!r}')
        key, value = item.split('=', 1)
        parts = key.strip().split('.')
        try:
            parsed = parse_yaml(value)
        except yaml.YAMLError as exc:
            msg = f'--set {_shown(item)!r}: {yaml_problem(exc)}'
            raise ConfigError(msg) from None
        node = out
        for i, p in enumerate(parts[:-1]):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                done = '.'.join(parts[: i + 1])
                msg = f'--set {_shown(item)!r}: {done} was given a value by an earlier --set'
                raise ConfigError(msg)
        if isinstance(node.get(parts[-1]), dict):
            msg = f'--set {_shown(item)!r}: {key.strip()} has keys set by an earlier --set'
            raise ConfigError(msg)
        node[parts[-1]] = parsed
    return out


def run_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Nested config overrides from the ``run`` flags."""

    o = _parse_set(args.set or [])
    run = o.setdefault('run', {})
    if not isinstance(run, dict):
        raise ConfigError(f'run: expected a mapping (section), got {_shown(repr(run))}')
    for flag, key in (
        ('predictor', 'predictor'),
        ('duration', 'duration_s'),
        ('seed', 'seed'),
        ('mode', 'mode'),
        ('scenario', 'scenario'),
    ):
        v = getattr(args, flag, None)
        if v is not None:
            run[key] = v
    if getattr(args, 'predictor_command', None):
        run['predictor_command'] = args.predictor_command
        run.setdefault('predictor', 'external')
    if args.sea_state is not None:
        sea = o.setdefault('sea', {})
        if not isinstance(sea, dict):
            raise ConfigError(f'sea: expected a mapping (section), got {_shown(repr(sea))}')
        sea['preset'] = _sea_preset(args.sea_state)
    if args.no_record:
        run['record'] = False
    if args.no_report:
        run['report'] = False
    return o


def _sea_preset(name: str) -> str:
    """'4' or 'b4' → 'beaufort_4'; 'wmo4' → 'wmo_4'; full names pass through."""
    n = name.strip().lower().replace('-', '_')
    if n.isdigit():
        return f'beaufort_{n}'
    if n.startswith('b') and n[1:].isdigit():
        return f'beaufort_{n[1:]}'
    if n.startswith('wmo') and n[3:].lstrip('_').isdigit():
        return f'wmo_{n[3:].lstrip("_")}'
    return n


def cmd_run(args: argparse.Namespace) -> int:
    from wave_bringup.config import (
        load_config,  # lazy: CLI startup (the config pulls every package)
    )
    from wave_bringup.experiment import (
        run_experiment,  # lazy: CLI startup (the config pulls every package)
    )

    try:
        cfg = load_config(args.config, run_overrides(args))
    except ConfigError as exc:
        print(f'wavecomp: configuration error: {exc}', file=sys.stderr)
        return 2
    prefix: dict[str, list[str]] = {}
    for item in args.launch_prefix or []:
        role, sep, command = item.partition('=')
        if not sep or not command.strip():
            print(
                f'wavecomp: --launch-prefix {item!r}: expected ROLE=COMMAND, e.g. '
                f'wave_sim="ip netns exec host_a"',
                file=sys.stderr,
            )
            return 2
        if role.strip() in prefix:
            print(
                f'wavecomp: --launch-prefix {item!r}: role {role.strip()!r} is given twice '
                '(one launch prefix per node; chain the commands in one)',
                file=sys.stderr,
            )
            return 2
        try:
            prefix[role.strip()] = shlex.split(command)
        except ValueError as exc:  # an unterminated quote or a trailing backslash
            print(
                f'wavecomp: --launch-prefix {item!r}: {str(exc).lower()} (shell quoting); '
                f'expected ROLE=COMMAND, e.g. wave_sim="ip netns exec host_a"',
                file=sys.stderr,
            )
            return 2
    from wave_bringup.graph import LiveView  # lazy: CLI startup (as the config)

    try:
        live = LiveView.from_args(args.live, args.live_host)
    except ValueError as exc:
        print(f'wavecomp: {exc}', file=sys.stderr)
        return 2
    if live is not None and live.warning():
        print(f'wavecomp: {live.warning()}', file=sys.stderr)
    out = Path(args.out)
    created = [d for d in (out, *out.parents) if not d.exists()]
    if (why := _unwritable(out)) is not None:
        _remove_empty(created)
        print(f'wavecomp: --out {str(out)!r}: cannot write a run there: {why}', file=sys.stderr)
        return 2
    from wave_bringup.orchestrator import (
        OrchestratorError,  # lazy: CLI startup (the config pulls every package)
    )

    try:
        result = run_experiment(
            cfg, out, run_id=args.run_id, progress=not args.quiet, launch_prefix=prefix, live=live
        )
    except OrchestratorError as exc:  # refused before anything started (a bad launch prefix)
        _remove_empty(created)
        print(f'wavecomp: {exc}', file=sys.stderr)
        return 2
    return int(result.get('exit_code', 1))


def _unwritable(out: Path) -> str | None:
    """Why no run can be written under ``out`` (None if it can): it, or a parent, is not a
    directory, or creating it or a file in it fails (read-only, permissions, /proc, ...).

    Creates ``out`` (as the run would) and a temporary file in it, which is removed.
    """
    for d in (out, *out.parents):
        if d.exists() and not d.is_dir():
            return f'{str(d)!r} is not a directory' if d != out else 'not a directory'
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix='.wavecomp-write-probe-', dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        name = errno.errorcode.get(exc.errno) if exc.errno else None
        return f'{exc.strerror or exc}' + (f' ({name})' if name else '')
    return None


def _remove_empty(created: list[Path]) -> None:
    """Remove the directories the ``--out`` check made (deepest first) while they are empty."""
    for d in created:
        try:
            d.rmdir()
        except OSError:
            break


def cmd_config(args: argparse.Namespace) -> int:
    from wave_bringup.config import (  # lazy: CLI startup (the config pulls every package)
        DEFAULTS_HEADER,
        config_dict,
        load_config,
    )

    try:
        cfg = load_config(args.config, _parse_set(args.set or []))
    except ConfigError as exc:
        print(f'wavecomp: configuration error: {exc}', file=sys.stderr)
        return 2
    if args.annotated:
        print(annotated_yaml(cfg, DEFAULTS_HEADER), end='')
    else:
        print(yaml.safe_dump(config_dict(cfg), sort_keys=False), end='')
    return 0


def predictor_listing(verbose: bool = True) -> tuple[str, int]:
    """The text of ``wavecomp predictors`` and its exit code (1 if an installed plugin is broken).

    Every built-in and installed predictor: name, where it comes from, summary and (``verbose``)
    its parameters, ``--set predictor.<name>.<field>=`` keys, with default, range and meaning.
    """

    from wave_bringup.config import (  # lazy: CLI startup (the config pulls every package)
        PLUGIN_ERRORS,
        RunConfig,
    )
    from wave_predictor.registry import (
        ENTRY_POINT_GROUP,
        PluginError,
        plugin_problems,
        predictor_names,
        predictor_spec,
    )  # lazy: CLI startup (the config pulls every package)

    lines: list[str] = []
    broken = dict(plugin_problems())
    default = RunConfig().predictor
    for name in predictor_names(node_only=False):
        try:
            spec = predictor_spec(name)
        except PluginError as exc:
            broken[name] = PLUGIN_ERRORS.get(name, str(exc))
            continue
        tags = [spec.origin] + (['the default'] if name == default else [])
        tags += [] if spec.node else ['offline only (no node)']
        lines.append(f'{name}  [{", ".join(tags)}]')
        lines.append(f'    {spec.summary}')
        if verbose:
            for f in dataclasses.fields(spec.config_cls):
                d = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
                doc = f.metadata.get('doc', '')
                lines.append(
                    f'    predictor.{name}.{f.name} = {d!r}  ({describe(spec.config_cls, f.name)})'
                    + (f'  {doc}' if doc else '')
                )
    for name, why in sorted(broken.items()):
        lines.append(f'{name}  [BROKEN plugin: cannot be used]')
        lines.append(f'    {why}')
    lines.append(
        f'Plugins: entry points in the group {ENTRY_POINT_GROUP!r} (docs/predictor_api.md); '
        'settings common to every predictor are predictor.<field> (wavecomp config --annotated).'
    )
    return '\n'.join(lines), int(bool(broken))


def cmd_predictors(args: argparse.Namespace) -> int:
    text, code = predictor_listing(verbose=not args.brief)
    print(text)
    return code


def cmd_bench(args: argparse.Namespace) -> int:
    from wave_bringup.bench import (
        main as bench_main,  # lazy: CLI startup (the config pulls every package)
    )

    return bench_main(args)


def _delegate(module: str, func: str, argv: list[str]) -> int:

    mod = importlib.import_module(module)
    return int(getattr(mod, func)(argv) or 0)


DELEGATED = {
    'predict-league': (
        'wave_bringup.league',
        'main',
        "the predictors' league tables on the buoy record and seeded JONSWAP seas (issue 18)",
    ),
    'bench-live': (
        'wave_bringup.bench_live',
        'main',
        'what the live view (--live) costs a lockstep run: real-time factor and its CPU',
    ),
    'predict-eval': (
        'wave_bringup.offline',
        'predict_eval_main',
        'score predictors offline on a CSV record, a bag or a synthetic sea',
    ),
    'predict-bench': (
        'wave_bringup.offline',
        'predict_bench_main',
        'per-sample CPU cost of each predictor at 100 Hz input',
    ),
    'filter-report': (
        'wave_bringup.offline',
        'filter_report_main',
        'verification report of the H-infinity filter (design, responses, Fig. 8)',
    ),
    'bag': ('wave_bringup.bag.cli', 'bag_main', 'bag info / bag recover (after a SIGKILL)'),
    'replay': (
        'wave_bringup.bag.replay',
        'replay_main',
        'publish a recorded bag, like ros2 bag play',
    ),
    'replay-predict': (
        'wave_bringup.replay_predict',
        'replay_predict_main',
        'replay one recording into several predictors and print a league table',
    ),
    'report': (
        'wave_bringup.report',
        'report_main',
        'render the HTML report of a run from its bag',
    ),
    'chain-eval': (
        'wave_bringup.chain_eval',
        'main',
        'score filters and predictors open-loop on the deck as the graph sees it (no ROS)',
    ),
    'check-predictor': (
        'wave_bringup.check_predictor',
        'main',
        'check a predictor (NAME or --command CMD) against the predictor contract',
    ),
    'compare': (
        'wave_bringup.compare',
        'compare_main',
        'run a predictor x sea-state x seed matrix',
    ),
}


def build_parser() -> argparse.ArgumentParser:
    from wave_bringup.config import (
        PREDICTOR_NAMES,
        RunConfig,
    )  # lazy: the config pulls every package

    p = argparse.ArgumentParser(
        prog='wavecomp',
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest='command', metavar='COMMAND')

    r = sub.add_parser(
        'run',
        help='run one closed-loop experiment (one process per node)',
        description='Run one closed-loop experiment: every node in its own process on a '
        'private ROS domain, recorded to runs/<run_id>/, metrics printed at the end.',
    )
    r.add_argument(
        '--config', type=Path, help='experiment YAML (overrides wave_bringup/config/default.yaml)'
    )
    r.add_argument('--sea-state', help="sea preset: 'beaufort_4' (or 4, b4), 'wmo_3', ...")
    r.add_argument(
        '--predictor', help=' | '.join(PREDICTOR_NAMES) + f' (default {RunConfig().predictor})'
    )
    r.add_argument(
        '--predictor-command',
        metavar='"CMD ..."',
        help="run this command as the graph's predictor process (any language; it gets the "
        'params file, the ROS arguments and -r __node:=wave_predictor): sets run.predictor '
        "'external' and run.predictor_command (docs/predictor_api.md §6)",
    )
    r.add_argument('--duration', type=float, help='sim time [s]')
    r.add_argument('--seed', type=int, help='seed of every random generator')
    r.add_argument('--mode', choices=('lockstep', 'realtime'), help='time model')
    r.add_argument(
        '--scenario', choices=('sea', 'step'), help="'step' = the paper's heave step test (Fig. 10)"
    )
    r.add_argument(
        '--out', default='runs', help='parent directory of the run directory (default: runs)'
    )
    r.add_argument('--run-id', help='name of the run directory (default: time_predictor_sea_seed)')
    r.add_argument(
        '--set', action='append', metavar='SECTION.KEY=VALUE', help='override any config key'
    )
    r.add_argument(
        '--live',
        nargs='?',
        type=int,
        const=8765,
        metavar='PORT',
        help='serve the run live to Foxglove / Lichtblick (Foxglove WebSocket) on PORT (default '
        '8765; 0: any free port, said at start and in runs/<id>/live.json); it changes nothing '
        'in the run. With --mode realtime you watch it at sea speed (docs/live.md)',
    )
    r.add_argument(
        '--live-host',
        metavar='HOST',
        help='address the live view listens on (default 127.0.0.1, this machine only; 0.0.0.0 '
        'exposes it to the network, without authentication); implies --live',
    )
    r.add_argument('--no-record', action='store_true', help='do not record a bag')
    r.add_argument('--no-report', action='store_true', help='do not render the report')
    r.add_argument('--quiet', action='store_true', help='no progress bar')
    r.add_argument(
        '--launch-prefix',
        action='append',
        metavar='ROLE=COMMAND',
        help='run one node under a command that execs it, like ROS launch-prefix; roles: recorder, '
        'live_view, '
        'wave_sim, hinf_filter, predictor, stewart_controller. E.g. wave_sim="ip netns exec '
        'host_a" puts the simulator on another (network-namespace) host; see docs/multihost.md',
    )
    r.set_defaults(func=cmd_run)

    c = sub.add_parser('config', help='print the resolved configuration (validated)')
    c.add_argument('--config', type=Path)
    c.add_argument('--set', action='append', metavar='SECTION.KEY=VALUE')
    c.add_argument(
        '--annotated', action='store_true', help='comment every key with its unit and allowed range'
    )
    c.set_defaults(func=cmd_config)

    lp = sub.add_parser(
        'predictors',
        help='list the built-in and installed (plugin) predictors with their parameters',
        description='List every predictor a run, compare, predict-eval or replay-predict can name: '
        'the built-ins and the installed plugins (entry point group wavecomp.predictors), where '
        'each comes from, its summary and its parameters (--set predictor.<name>.<field>=...). '
        'Exit 1 if an installed plugin cannot be used (it is listed with the reason).',
    )
    lp.add_argument('--brief', action='store_true', help='names and summaries only')
    lp.set_defaults(func=cmd_predictors)

    from wave_bringup.bench import (
        add_arguments as bench_arguments,
    )  # lazy: CLI startup (as the config)

    b = sub.add_parser('bench', help='real-time factor of the graph (multi-process and in-process)')
    bench_arguments(b).set_defaults(func=cmd_bench)

    for name, (_m, _f, helptext) in DELEGATED.items():
        d = sub.add_parser(name, help=helptext, add_help=False)
        d.add_argument('rest', nargs=argparse.REMAINDER)
    return p


def main(argv: list[str] | None = None) -> int:
    """``wavecomp …``; a reader that closes the pipe early (``wavecomp bag info X | head``) ends
    the output quietly (exit 141 = 128 + SIGPIPE, as a shell tool would), not with a traceback."""
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args[:1] in (
            ['run'],
            ['compare'],
        ):  # a signal even during the imports is an orderly stop
            with stop_on_signals():
                return _main(args)
        return _main(args)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's final flush must not fail too
        return 128 + signal.SIGPIPE


def _main(argv: list[str] | None = None) -> int:
    _ros_defaults()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:
        module, func, _h = DELEGATED[argv[0]]
        return _delegate(module, func, argv[1:])
    parser = build_parser()
    from wave_bringup.graph import live_flag_argv  # lazy: CLI startup (as the config)

    args = parser.parse_args(live_flag_argv(argv))
    if not getattr(args, 'func', None):
        parser.print_help()
        return 1
    return int(args.func(args))


if __name__ == '__main__':
    raise SystemExit(main())
