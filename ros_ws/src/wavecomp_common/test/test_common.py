"""The shared contract: pose conventions (cross-checked with scipy), config validation, domain leases."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation

from wavecomp_common.config import (
    ConfigError,
    flatten,
    from_mapping,
    param,
    section,
    subset,
    to_mapping,
    validate,
)
from wavecomp_common.domain import LOCK_DIR_ENV, lease_domain, lock_dir
from wavecomp_common.pose import (
    pose_is_finite,
    pose_to_vector,
    quat_from_rpy,
    rpy_from_quat,
    vector_to_pose,
)
from wavecomp_common.time_utils import ns_to_stamp, stamp_to_ns


def test_rpy_quat_match_scipy_fixed_axis_xyz() -> None:
    rng = np.random.default_rng(42)
    for _ in range(2000):
        e = rng.uniform([-np.pi, -np.pi / 2 + 1e-3, -np.pi], [np.pi, np.pi / 2 - 1e-3, np.pi])
        ref = Rotation.from_euler('xyz', e)
        q = quat_from_rpy(*e)
        # same rotation (q and -q are the same rotation)
        assert min(np.abs(q - ref.as_quat()).max(), np.abs(q + ref.as_quat()).max()) < 1e-12
        np.testing.assert_allclose(rpy_from_quat(*ref.as_quat()), ref.as_euler('xyz'), atol=1e-9)


def test_pose_vector_round_trip_and_finiteness() -> None:
    v = np.array([0.1, -0.2, 2.3, 0.05, -0.04, 0.3])
    p = vector_to_pose(v)
    np.testing.assert_allclose(pose_to_vector(p), v, atol=1e-12)
    assert pose_is_finite(p)
    p.position.z = float('nan')
    assert not pose_is_finite(p)
    assert not pose_is_finite(
        Pose(orientation=Pose().orientation.__class__(x=0.0, y=0.0, z=0.0, w=0.0))
    )


def test_stamp_ns_round_trip() -> None:
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345):
        assert stamp_to_ns(ns_to_stamp(ns)) == ns


@dataclass(frozen=True)
class _Inner:
    gain: float = param(1.0, 0.0, 2.0, 'x', 'a gain')
    names: tuple[str, ...] = param(('a',), doc='names')


@dataclass(frozen=True)
class _Outer:
    n: int = param(3, 1, 10)
    mode: str = param('a', choices=('a', 'b'))
    inner: _Inner = section(_Inner)

    def __post_init__(self) -> None:
        validate(self)


def test_subset_keeps_the_declarations_and_validates() -> None:
    view = subset(_Outer, ('mode', 'n'), 'View', 'a view', __name__)
    assert [f.name for f in dataclasses.fields(view)] == ['mode', 'n']
    src = {f.name: f for f in dataclasses.fields(_Outer)}
    for f in dataclasses.fields(view):
        assert f.default == src[f.name].default and f.metadata == src[f.name].metadata
    assert flatten(view(n=5)) == {'mode': 'a', 'n': 5}
    with pytest.raises(ConfigError, match=r'n: 0 is out of range; allowed \[1, 10\]'):
        view(n=0)
    tuple_view = subset(_Inner, ('names',), 'Names', 'names only', __name__)
    assert tuple_view().names == ('a',)  # a default factory is kept
    with pytest.raises(ConfigError, match='no field'):
        subset(_Outer, ('gain',), 'Bad', '', __name__)


def test_from_mapping_validates_and_names_keys() -> None:
    cfg = from_mapping(_Outer, {'n': 4, 'inner': {'gain': 2}})
    assert cfg.inner.gain == 2.0 and isinstance(cfg.inner.gain, float)
    assert flatten(cfg) == {'n': 4, 'mode': 'a', 'inner.gain': 2.0, 'inner.names': ['a']}
    assert from_mapping(_Outer, to_mapping(cfg)) == cfg
    cases = [
        ({'n': 0}, 'n: 0 is out of range; allowed [1, 10]'),
        ({'n': True}, 'n: expected an integer'),
        ({'mode': 'c'}, "mode: 'c' is not allowed; allowed one of 'a', 'b'"),
        ({'inner': {'gain': 3.0}}, 'inner.gain: 3.0 is out of range; allowed [0.0, 2.0] x'),
        ({'inner': {'gian': 1.0}}, "unknown key 'inner.gian'"),
        ({'inner': {'names': 'ab'}}, 'inner.names: expected a list'),
        ({'inner': {'names': [1]}}, 'inner.names[0]: expected a string'),
    ]
    for data, text in cases:
        with pytest.raises(ConfigError) as err:
            from_mapping(_Outer, data)
        assert text in str(err.value)


def test_domain_leases_are_exclusive() -> None:
    with lease_domain() as a, lease_domain() as b:
        assert a.domain_id != b.domain_id
        with lease_domain(preferred=a.domain_id) as c:
            assert c.domain_id not in (a.domain_id, b.domain_id)
    with lease_domain(preferred=a.domain_id) as d:  # released: can be had again
        assert d.domain_id == a.domain_id


def test_the_domain_locks_are_machine_wide_whatever_tmpdir_says(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """DDS domains are machine-wide: a process whose $TMPDIR differs (another shell, user or test
    session) must not lease a domain another process holds (it did, with the locks under $TMPDIR)."""

    monkeypatch.delenv(LOCK_DIR_ENV, raising=False)
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    assert lock_dir() == Path('/tmp/wavecomp_domains')
    with lease_domain() as held:
        probe = (
            'import sys; from wavecomp_common.domain import lease_domain; '
            f'sys.exit(0 if lease_domain(preferred={held.domain_id}).domain_id != '
            f'{held.domain_id} else 1)'
        )
        env = {k: v for k, v in os.environ.items() if k != LOCK_DIR_ENV}
        env['TMPDIR'] = str(tmp_path)
        assert subprocess.run([sys.executable, '-c', probe], env=env, timeout=60).returncode == 0
    monkeypatch.setenv(LOCK_DIR_ENV, str(tmp_path / 'locks'))
    assert lock_dir() == tmp_path / 'locks' and (tmp_path / 'locks').is_dir()
