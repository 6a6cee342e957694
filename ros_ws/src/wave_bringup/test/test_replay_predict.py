"""replay-predict: one recording into several predictor nodes, byte-identical input, NRMSE.

Stand-in predictor nodes (same topic interface as wave_predictor's) make the expected scores
known in closed form: ``hold`` repeats the newest input (persistence: for y = A sin(wt) the
NRMSE at horizon h is ~2|sin(wh/2)|), ``seer`` reads the recorded truth ahead (NRMSE 0).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.serialization import serialize_message

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.writer import BagWriter
from wave_bringup.replay_predict import (
    league_table,
    path_horizon_s,
    replay_predict,
    replay_predict_main,
    results_json,
)
from wavecomp_common.contract import DATA_QOS
from wavecomp_common.pose import quat_from_rpy
from wavecomp_common.time_utils import ns_to_stamp

RATE_HZ, DURATION_S, FREQ_HZ, PATH_DT_S, N_PATH = 20.0, 10.0, 0.5, 0.05, 61
AMP = np.array([1.5, 0.05, 0.03])  # heave [m], roll, pitch [rad]


def motion(t: np.ndarray) -> np.ndarray:
    """(n, 3) heave, roll, pitch of the synthetic deck."""
    w = 2 * math.pi * FREQ_HZ
    return np.column_stack(
        [AMP[0] * np.sin(w * t), AMP[1] * np.sin(w * t + 0.3), AMP[2] * np.cos(w * t)]
    )


def pose_at(t_ns: int, hrp: np.ndarray) -> PoseStamped:
    m = PoseStamped()
    ns_to_stamp(t_ns, m.header.stamp)
    m.header.frame_id = 'world'
    m.pose.position.z = float(hrp[0])
    q = quat_from_rpy(hrp[1], hrp[2], 0.0)
    m.pose.orientation.x, m.pose.orientation.y = float(q[0]), float(q[1])
    m.pose.orientation.z, m.pose.orientation.w = float(q[2]), float(q[3])
    return m


@pytest.fixture
def run_bag(tmp_path: Path) -> Path:
    """A recorded run: /deck/pose_true (a bit denser) and /deck/pose_filtered at 20 Hz."""
    bag = tmp_path / 'run'
    n = int(DURATION_S * RATE_HZ)
    with BagWriter(bag) as w:
        w.add_topic('/deck/pose_true', 'geometry_msgs/msg/PoseStamped')
        w.add_topic('/deck/pose_filtered', 'geometry_msgs/msg/PoseStamped')
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        t_true = np.arange(int((DURATION_S + 4) * 100)) / 100.0
        for t, row in zip(t_true, motion(t_true)):
            ns = int(round(t * 1e9))
            w.write('/deck/pose_true', serialize_message(pose_at(ns, row)), ns)
        t_in = np.arange(n) / RATE_HZ
        for t, row in zip(t_in, motion(t_in)):
            ns = int(round(t * 1e9))
            w.write('/deck/pose_filtered', serialize_message(pose_at(ns, row)), ns)
    return bag


class StandIn(Node):
    """A predictor node with the contract interface; ``kind`` picks the forecast."""

    def __init__(self, kind: str, **kwargs: Any) -> None:
        super().__init__(f'{kind}_predictor', **kwargs)
        self.kind = kind
        self.pub = self.create_publisher(PathMsg, 'deck/pose_predicted', DATA_QOS)
        self.create_subscription(PoseStamped, 'deck/pose_filtered', self.on_input, DATA_QOS)

    def on_input(self, msg: PoseStamped) -> None:
        t0 = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        out = PathMsg()
        out.header = msg.header
        for i in range(N_PATH):
            ns = t0 + int(round(i * PATH_DT_S * 1e9))
            out.poses.append(
                pose_at(ns, motion(np.array([ns / 1e9]))[0])
                if self.kind == 'seer'
                else _restamp(msg, ns)
            )
        self.pub.publish(out)


def _restamp(msg: PoseStamped, ns: int) -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = msg.header.frame_id
    ns_to_stamp(ns, p.header.stamp)
    p.pose = msg.pose
    return p


FACTORIES = {
    k: (lambda ctx, overrides, k=k: StandIn(k, context=ctx, parameter_overrides=overrides))
    for k in ('hold', 'seer')
}


def test_league_table_scores_and_identical_input(run_bag: Path) -> None:
    horizons = (0.25, 0.5, 1.0)
    results = replay_predict(
        run_bag, ['hold', 'seer'], horizons, factories=FACTORIES, warmup_fraction=0.2
    )
    n_in = int(DURATION_S * RATE_HZ)
    from wave_bringup.bag.reader import read_messages

    expected_sha = hashlib.sha256(
        b''.join(m.data for m in read_messages(run_bag, topics=['/deck/pose_filtered']))
    ).hexdigest()
    by = {r.predictor: r for r in results}
    for r in results:
        assert not r.error and r.inputs == r.answers == n_in and r.misses == 0
        assert r.input_sha256 == expected_sha  # byte-identical input for each
    assert all(v < 1e-3 for d in by['seer'].nrmse.values() for v in d)
    # persistence on a sinusoid: NRMSE(h) computed on the same grid, ~ 2|sin(pi f h)|
    t = np.arange(n_in)[int(0.2 * n_in) :] / RATE_HZ
    for j, h in enumerate(horizons):
        ok = t + h <= DURATION_S + 3.99
        y, y_h = motion(t[ok]), motion(t[ok] + h)
        for d, dof in enumerate(('heave', 'roll', 'pitch')):
            ref = np.sqrt(np.mean((y[:, d] - y_h[:, d]) ** 2)) / np.std(y_h[:, d])
            assert by['hold'].nrmse[dof][j] == pytest.approx(ref, rel=1e-6, abs=1e-6)
        assert by['hold'].nrmse['heave'][j] == pytest.approx(
            2 * abs(math.sin(math.pi * FREQ_HZ * h)), rel=0.1
        )
    text = league_table(results, 'title')
    assert 'NRMSE heave' in text and 'hold' in text and expected_sha in text
    assert text.index('seer') < text.index('hold')  # ranked best first
    js = results_json(results)
    assert js['hold']['input_sha256'] == expected_sha and len(js['seer']['nrmse']['roll']) == 3


def test_errors(run_bag: Path, tmp_path: Path) -> None:
    with pytest.raises(BagError, match='horizons'):
        replay_predict(run_bag, ['hold'], (0.0,), factories=FACTORIES)
    with pytest.raises(BagError, match='warmup'):
        replay_predict(run_bag, ['hold'], warmup_fraction=1.0, factories=FACTORIES)
    empty = tmp_path / 'empty'
    with BagWriter(empty) as w:
        w.add_topic('/deck/pose_true', 'geometry_msgs/msg/PoseStamped')
    with pytest.raises(BagError, match='needs'):
        replay_predict(empty, ['hold'], factories=FACTORIES)
    assert (
        replay_predict_main([str(empty), '--predictors', 'hold']) == 2
    )  # a bag without what it needs: bad input
    with pytest.raises(SystemExit):
        replay_predict_main([str(run_bag)])  # --predictors is required


def test_path_parser_matches_rclpy() -> None:
    from rclpy.serialization import deserialize_message

    from wave_bringup.bag.samples import Sample, cdr, sample_message
    from wave_bringup.replay_predict import path_arrays, path_stamp_ns

    for frame, n in (('world', 61), ('', 3), ('a_longer_frame_name', 0)):
        msg = sample_message('nav_msgs/msg/Path', np.random.default_rng(n), 123_456_789_012, n)
        msg.header.frame_id = frame
        for p in msg.poses:
            p.header.frame_id = frame
        for data in (serialize_message(msg), cdr(Sample('/p', 'nav_msgs/msg/Path', msg))):
            back = deserialize_message(data, PathMsg)
            st, pos, quat = path_arrays(data)
            assert path_stamp_ns(data) == 123_456_789_012
            assert st.tolist() == [
                p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in back.poses
            ]
            assert pos.tolist() == [
                [p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in back.poses
            ]
            assert quat.tolist() == [
                [
                    p.pose.orientation.x,
                    p.pose.orientation.y,
                    p.pose.orientation.z,
                    p.pose.orientation.w,
                ]
                for p in back.poses
            ]


def test_real_persistence_node_scores_like_hold(run_bag: Path) -> None:
    """wave_predictor's persistence node (in-process) on the same input = the stand-in hold."""
    pytest.importorskip('wave_predictor.nodes')
    horizons = (0.25, 0.5, 1.0)
    real, hold = replay_predict(
        run_bag,
        ['persistence', 'hold'],
        horizons,
        warmup_fraction=0.2,
        factories={'hold': FACTORIES['hold']},
        params={'horizon_s': 1.0, 'path_dt_s': 0.05, 'fusion_alpha': 1.0},
    )
    assert not real.error and real.answers == real.inputs == int(DURATION_S * RATE_HZ)
    assert real.input_sha256 == hold.input_sha256
    for dof in ('heave', 'roll', 'pitch'):
        assert real.nrmse[dof] == pytest.approx(hold.nrmse[dof], abs=1e-9)


def test_a_param_that_is_not_yaml_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--param values are parsed as YAML like --set values: invalid YAML (or an overlong integer)
    exits 2 naming the item, before any bag is read (was a yaml traceback)."""
    missing = str(tmp_path / 'no_bag')
    assert replay_predict_main([missing, '--predictors', 'persistence', '--param', 'a:=[']) == 2
    err = capsys.readouterr().err
    assert "--param 'a:=[': not valid YAML" in err and '(line 1, column 2)' in err
    big = 'a:=' + '9' * 5000
    assert replay_predict_main([missing, '--predictors', 'persistence', '--param', big]) == 2
    assert '--param' in capsys.readouterr().err


def test_default_horizons_stop_at_the_path_and_an_unscored_one_is_said(
    run_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The default horizons are those the Paths reach (persistence, horizon_s 1 s: 0.25, 0.5, 1);
    one asked beyond (2 s) is not scored: said on stderr, exit 1 (was a silent nan column)."""
    pytest.importorskip('wave_predictor.nodes')
    assert path_horizon_s(run_bag, {}) == 1.0  # no params file: the predictor default
    assert path_horizon_s(run_bag, {'horizon_s': 2.5}) == 2.5
    out = tmp_path / 'r.json'
    base = [str(run_bag), '--predictors', 'persistence', '--warmup-fraction', '0.2']
    base += ['--param', 'fusion_alpha:=1.0', '--mode', 'inprocess']
    assert replay_predict_main([*base, '--json', str(out)]) == 0
    got = json.loads(out.read_text())['persistence']
    assert got['horizons_s'] == [0.25, 0.5, 1.0] and min(got['n_scored']) > 0
    capsys.readouterr()
    assert replay_predict_main([*base, '--horizons', '0.5', '2']) == 1
    err = capsys.readouterr().err
    assert 'not scored (nan): horizon(s) 2 s for persistence' in err and 'horizon_s' in err
