"""Predictor plugins (issue 16): a package that declares an entry point in ``wavecomp.predictors``
is listed, configured, run in the graph, compared and scored offline by its name; a plugin that
raises is contained; one that does not import stops the run before anything starts.

The example plugin (examples/predictor_plugin, written from docs/predictor_api.md) and two broken
ones made here are installed with pip into temporary ``--target`` directories that only the
subprocesses of these tests see (``PYTHONPATH``), never into the project's .venv, so no entry
point is left behind for the rest of the suite. (A ``venv --system-site-packages`` made from the
project's venv would see the base interpreter's packages, not the venv's.)
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.multiprocess

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / 'examples' / 'predictor_plugin'
WAVECOMP = [sys.executable, '-m', 'wave_bringup.cli']

BROKEN_PYPROJECT = """
[build-system]
requires = ["flit_core>=3.9,<4"]
build-backend = "flit_core.buildapi"

[project]
name = "wavecomp-test-broken"
version = "0.0.1"
description = "two broken wavecomp predictor plugins (tests only)"

[project.entry-points."wavecomp.predictors"]
raises_in_predict = "wavecomp_test_broken:RaisesInPredict"
bad_import = "wavecomp_test_not_there:Predictor"
"""

BROKEN_MODULE = '''
"""Broken plugins for tests: a persistence predictor whose predict raises after 50 samples."""

from wave_predictor.persistence import PersistencePredictor


class RaisesInPredict(PersistencePredictor):
    """persistence that raises in predict after 50 samples (test plugin)"""

    name = 'raises_in_predict'

    def __init__(self, sample_dt_s):
        super().__init__(sample_dt_s)

    def _predict(self, horizons_s):
        if self.n_updates > 50:
            raise RuntimeError('plugin bug: index out of range in my model')
        return super()._predict(horizons_s)
'''


def _pip_target(src: Path, target: Path) -> None:
    """Build ``src`` with the venv's flit_core (no network) and install it into ``target``."""
    subprocess.run(
        [
            sys.executable,
            '-m',
            'pip',
            'install',
            '--quiet',
            '--no-index',
            '--no-build-isolation',
            '--no-deps',
            '--disable-pip-version-check',
            '--target',
            str(target),
            str(src),
        ],
        check=True,
        timeout=300,
    )


@pytest.fixture(scope='module')
def plugin_paths(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """PYTHONPATH values: 'example' (the example only), 'all' (example + the broken ones)."""
    base = tmp_path_factory.mktemp('plugins')
    _pip_target(EXAMPLE, base / 'example')
    src = base / 'broken_src'
    (src / 'wavecomp_test_broken').mkdir(parents=True)
    (src / 'pyproject.toml').write_text(BROKEN_PYPROJECT)
    (src / 'wavecomp_test_broken' / '__init__.py').write_text(textwrap.dedent(BROKEN_MODULE))
    _pip_target(src, base / 'broken')
    return {
        'example': str(base / 'example'),
        'all': os.pathsep.join([str(base / 'example'), str(base / 'broken')]),
    }


def wavecomp(
    args: list[str], pythonpath: str, timeout: float = 240.0
) -> subprocess.CompletedProcess:
    """The CLI in its own process group; on a timeout the whole group is killed (the nodes it
    started too: an orphaned node would answer on a domain a later test leases)."""
    env = dict(os.environ, PYTHONPATH=pythonpath)
    with subprocess.Popen(
        [*WAVECOMP, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    ) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_the_listing_shows_the_plugin_its_parameters_and_origin_and_names_a_broken_one(
    plugin_paths: dict[str, str],
) -> None:
    r = wavecomp(['predictors'], plugin_paths['example'])
    assert r.returncode == 0, r.stderr
    assert 'damped_trend  [plugin: wavecomp-example-predictor 0.1.0' in r.stdout
    assert 'predictor.damped_trend.alpha = 0.3  ([0.001, 1.0])' in r.stdout
    assert 'ar_short  [built-in, the default]' in r.stdout
    r = wavecomp(['predictors', '--brief'], plugin_paths['all'])
    assert r.returncode == 1  # an installed plugin cannot be used: said, and the exit code says so
    assert 'bad_import  [BROKEN plugin: cannot be used]' in r.stdout
    assert "entry point 'wavecomp_test_not_there:Predictor'" in r.stdout
    assert 'ModuleNotFoundError' in r.stdout
    assert 'raises_in_predict  [plugin: wavecomp-test-broken 0.0.1' in r.stdout


def test_a_plugin_parameter_out_of_range_is_refused_naming_it(plugin_paths: dict[str, str]) -> None:
    r = wavecomp(
        [
            'config',
            '--set',
            'run.predictor=damped_trend',
            '--set',
            'predictor.damped_trend.alpha=5',
        ],
        plugin_paths['example'],
    )
    assert r.returncode == 2
    assert 'predictor.damped_trend.alpha' in r.stderr and '[0.001, 1.0]' in r.stderr
    r = wavecomp(
        [
            'config',
            '--set',
            'run.predictor=damped_trend',
            '--set',
            'predictor.damped_trend.beta=0.2',
        ],
        plugin_paths['example'],
    )
    assert r.returncode == 0, r.stderr
    resolved = yaml.safe_load(r.stdout)
    assert resolved['predictor']['damped_trend']['beta'] == 0.2
    r = wavecomp(['config', '--set', 'run.predictor=damped_trend'], '')  # not installed here
    assert r.returncode == 2 and 'run.predictor' in r.stderr


def test_predict_eval_scores_a_plugin_by_name_with_its_parameters(
    plugin_paths: dict[str, str], tmp_path: Path
) -> None:
    """On a noise-free synthetic deck, a trend forecast beats persistence at 0.25 s (a smooth
    signal's first-order extrapolation error is O(h²) against persistence's O(h))."""
    args = ['predict-eval', '--synthetic', 'beaufort_4', '--duration-s', '120', '--quiet']
    out = tmp_path / 'scores.json'
    r = wavecomp(
        [*args, '--predictor', 'damped_trend,persistence', '--horizons', '0.25', '--set',
         'damped_trend.alpha=0.5', '--json', str(out)],
        plugin_paths['example'],
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    scores = json.loads(out.read_text())
    trend, pers = scores['damped_trend']['0.25'], scores['persistence']['0.25']
    assert math.isfinite(trend) and trend < pers
    bad = wavecomp([*args, '--predictor', 'damped_trend', '--set', 'damped_trend.alpha=5'],
                   plugin_paths['example'])  # fmt: skip
    assert bad.returncode == 2 and 'damped_trend.alpha: 5.0 is out of range' in bad.stderr


def test_a_plugin_runs_in_a_campaign_with_its_own_parameters(
    plugin_paths: dict[str, str], tmp_path: Path
) -> None:
    """compare → run: the plugin's node gets its --set parameter, answers every tick (no
    deadline misses) and its forecast drives the legs (NRMSE at τ below 1: better than no
    forecast of the deviation; heave reduced)."""
    out = tmp_path / 'cmp'
    r = wavecomp(
        ['compare', '--predictors', 'damped_trend', '--sea-states', '4', '--seeds', '3',
         '--duration', '8', '--warmup', '2', '--no-report', '--quiet', '--out', str(out),
         '--set', 'predictor.damped_trend.alpha=0.4'],
        plugin_paths['example'],
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    (run_dir,) = (out / 'runs').iterdir()
    m = json.loads((run_dir / 'metrics.json').read_text())
    assert m['exit_code'] == 0 and m['predictor'] == 'damped_trend'
    assert m['deadline_misses'] == 0 and m['legs']['commands_out_of_limits'] == 0
    assert m['prediction']['nrmse']['heave'] < 1.0 and m['reduction_pct']['heave'] > 0.0
    params = yaml.safe_load((run_dir / 'params' / 'predictor.yaml').read_text())
    assert params['wave_predictor']['ros__parameters']['alpha'] == 0.4


def test_a_plugin_that_raises_ends_the_run_with_exit_4_counted_and_legs_within_limits(
    plugin_paths: dict[str, str], tmp_path: Path
) -> None:
    r = wavecomp(
        ['run', '--predictor', 'raises_in_predict', '--duration', '6', '--set', 'run.warmup_s=1',
         '--no-report', '--quiet', '--out', str(tmp_path), '--run-id', 'broken'],
        plugin_paths['all'],
    )  # fmt: skip
    assert r.returncode == 4, r.stdout + r.stderr
    assert r.stdout.splitlines()[0].startswith(
        'wavecomp: run broken FAILED (exit 4): the predictor faulted'
    )
    m = json.loads((tmp_path / 'broken' / 'metrics.json').read_text())
    faults = m['predictor_faults']
    assert faults['count'] > 0
    # said as the node saw it (forecast fusion runs the plugin's predict inside its update), with
    # the frame that raised
    assert faults['first'].startswith('raises_in_predict.')
    assert (
        'RuntimeError: plugin bug: index out of range in my model (in _predict, __init__.py:'
        in (faults['first'])
    )
    assert m['legs']['commands_out_of_limits'] == 0 and m['deadline_misses'] == 0


def test_a_plugin_that_does_not_import_stops_the_run_before_anything_starts(
    plugin_paths: dict[str, str], tmp_path: Path
) -> None:
    r = wavecomp(
        ['run', '--predictor', 'bad_import', '--duration', '5', '--out', str(tmp_path)],
        plugin_paths['all'],
        timeout=60.0,
    )
    assert r.returncode == 2
    first = (r.stderr or r.stdout).splitlines()[0]
    assert "predictor plugin 'bad_import'" in first
    assert "'wavecomp_test_not_there:Predictor'" in first and 'ModuleNotFoundError' in first
    assert not any(tmp_path.iterdir())  # no run directory: nothing was started


EXTERNAL = ROOT / 'examples' / 'external_predictor' / 'trend_predictor_node.py'


def test_an_external_predictor_node_runs_as_the_graphs_predictor(tmp_path: Path) -> None:
    """--predictor-command: the example rclpy node (topic contract only, no wavecomp import) is
    started with the predictor's params file and renamed wave_predictor; the run passes every
    check of the orchestrator (heartbeat on /diagnostics, publishers by node name), answers every
    tick and its forecast drives the legs."""
    cmd = f'{sys.executable} {EXTERNAL}'
    r = wavecomp(
        ['run', '--predictor-command', cmd, '--duration', '6', '--set', 'run.warmup_s=1',
         '--no-report', '--quiet', '--out', str(tmp_path), '--run-id', 'ext'],
        '',
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    m = json.loads((tmp_path / 'ext' / 'metrics.json').read_text())
    assert m['predictor'] == 'external' and m['deadline_misses'] == 0
    assert m['legs']['commands_out_of_limits'] == 0
    assert m['prediction']['nrmse']['heave'] < 1.0 and m['reduction_pct']['heave'] > 0.0
    cfg = yaml.safe_load((tmp_path / 'ext' / 'config.yaml').read_text())
    assert cfg['run']['predictor_command'] == cmd
    log = (tmp_path / 'ext' / 'logs' / 'predictor.log').read_text()
    assert 'Traceback' not in log


@pytest.mark.parametrize(
    ('sets', 'message'),
    [
        (['run.predictor=external'], "run.predictor 'external' needs run.predictor_command"),
        (['run.predictor_command=ls'], "run.predictor must be 'external' (got 'ar_short')"),
        (
            ['run.predictor=external', 'run.predictor_command=/no/such/predictor --x'],
            "run.predictor_command: '/no/such/predictor' is not an executable",
        ),
        (['run.predictor=external', "run.predictor_command=ls 'unclosed"], 'is not a command line'),
    ],
)
def test_an_external_predictor_setting_that_cannot_work_is_refused(
    sets: list[str], message: str
) -> None:
    from wave_bringup.cli import _parse_set
    from wave_bringup.config import load_config
    from wavecomp_common.config import ConfigError

    with pytest.raises(ConfigError) as info:
        load_config(None, _parse_set(sets))
    assert message in str(info.value)


SLOPPY_NODE = '''
import sys
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import QoSProfile, ReliabilityPolicy

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def main():
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('sloppy')
    pub = node.create_publisher(Path, '/deck/pose_predicted', QOS)

    def on_pose(msg):  # answers everything, stale stamps too, in the wrong frame, 5 poses
        out = Path()
        out.header.frame_id = 'map'
        out.header.stamp = msg.header.stamp
        out.poses = [PoseStamped(header=msg.header, pose=msg.pose) for _ in range(5)]
        pub.publish(out)

    node.create_subscription(PoseStamped, '/deck/pose_filtered', on_pose, QOS)
    try:
        rclpy.spin(node)
    except Exception:
        pass
    rclpy.try_shutdown()


main()
'''


def test_check_predictor_passes_the_examples_and_names_what_a_sloppy_node_breaks(
    plugin_paths: dict[str, str], tmp_path: Path
) -> None:
    """The external example and the installed plugin pass every row; a node that answers stale
    stamps, in frame 'map', with 5 poses copied from the input (NaN and zero quaternions too) and
    no /diagnostics fails exactly those rows (exit 1)."""
    r = wavecomp(['check-predictor', '--command', f'{sys.executable} {EXTERNAL}'], '')
    assert r.returncode == 0, r.stdout + r.stderr
    assert '13/13 checks passed' in r.stdout
    r = wavecomp(['check-predictor', 'damped_trend', '--warmup', '100'], plugin_paths['example'])
    assert r.returncode == 0, r.stdout + r.stderr
    sloppy = tmp_path / 'sloppy.py'
    sloppy.write_text(SLOPPY_NODE)
    r = wavecomp(
        ['check-predictor', '--command', f'{sys.executable} {sloppy}', '--warmup', '60'], ''
    )
    assert r.returncode == 1, r.stdout + r.stderr
    failed = {line.split('  ')[2] for line in r.stdout.splitlines() if line.startswith('  FAIL')}
    assert failed == {
        'frame world, 21 poses per Path',
        'pose i stamped t + i·path_dt_s',
        'NaN input answered (coast or empty Path)',  # with its NaN pose copied into the Path
        'zero-quaternion input answered',
        'out-of-order stamp not answered',
        'duplicate stamp not answered',
        'heartbeat on /diagnostics as /wave_predictor',
    }, r.stdout


MUTE_NODE = '''
import sys
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import QoSProfile, ReliabilityPolicy

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
rclpy.init(args=sys.argv)
node = rclpy.create_node('mute')
node.create_publisher(Path, '/deck/pose_predicted', QOS)
node.create_subscription(PoseStamped, '/deck/pose_filtered', lambda m: None, QOS)
try:
    rclpy.spin(node)
except BaseException:
    pass
'''


def test_check_predictor_stops_early_on_a_node_that_never_answers(tmp_path: Path) -> None:
    """A node that connects but never answers fails 'answers the inputs' after MAX_MISSES
    deadlines, instead of waiting out every tick."""
    from wave_bringup.check_predictor import MAX_MISSES

    mute = tmp_path / 'mute.py'
    mute.write_text(MUTE_NODE)
    r = wavecomp(
        ['check-predictor', '--command', f'{sys.executable} {mute}', '--deadline', '0.2'], '',
        timeout=120.0,
    )  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'FAIL  answers the inputs' in r.stdout
    assert (
        f'no answer to {MAX_MISSES} inputs in a row (stopped after {MAX_MISSES} inputs' in r.stdout
    )
