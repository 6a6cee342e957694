"""The registry's plugin loader on entry points made in the test (nothing installed): a ready
PredictorSpec (the oracle's form) or a Predictor class is accepted, anything else refused naming
the entry point."""

from __future__ import annotations

import importlib.metadata
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from wave_predictor import registry
from wave_predictor.registry import PluginError, load_plugin, make_predictor, predictor_spec

MODULE = '''
import dataclasses
import numpy as np
from wave_predictor.base import Predictor
from wave_predictor.registry import PredictorSpec
from wavecomp_common.config import param, validate


@dataclasses.dataclass(frozen=True)
class GainConfig:
    gain: float = param(2.0, 0.0, 10.0, '', 'forecast = gain x newest sample')

    def __post_init__(self):
        validate(self)


class Gain(Predictor):
    """Newest sample times a gain (and an offset given to the factory)."""

    def __init__(self, dt, cfg, offset=0.0):
        super().__init__(dt)
        self.cfg, self.offset, self._y = cfg, offset, None

    def _update(self, t_s, y, dt_s):
        self._y = y

    def _predict(self, horizons_s):
        return np.tile(self.cfg.gain * self._y + self.offset, (horizons_s.size, 1))

    def _reset(self):
        self._y = None

    @property
    def healthy(self):
        return self._y is not None


SPEC = PredictorSpec(GainConfig, Gain, 'gain x newest sample', True, extra_kwargs=('offset',))
BAD_CONFIG = PredictorSpec(int, Gain, 'config_cls is not a dataclass', True)
NOT_A_PREDICTOR = object()
'''


@pytest.fixture
def plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    (tmp_path / 'wavecomp_test_specs.py').write_text(textwrap.dedent(MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = {
        name: importlib.metadata.EntryPoint(
            name, f'wavecomp_test_specs:{attr}', 'wavecomp.predictors'
        )
        for name, attr in (
            ('gain', 'SPEC'),
            ('bad_config', 'BAD_CONFIG'),
            ('thing', 'NOT_A_PREDICTOR'),
        )
    }
    monkeypatch.setattr(registry, 'plugin_entry_points', lambda: eps)
    load_plugin.cache_clear()
    yield
    load_plugin.cache_clear()


def test_a_ready_spec_is_used_as_it_is_with_its_origin_and_extra_keywords(plugins: None) -> None:
    spec = predictor_spec('gain')
    assert spec.summary == 'gain x newest sample' and spec.extra_kwargs == ('offset',)
    assert spec.origin.startswith('plugin: ') and 'wavecomp_test_specs:SPEC' in spec.origin
    p = make_predictor('gain', 0.02, gain=3.0, offset=0.5)  # a config field and an extra keyword
    p.update(1.0, np.array([1.0, 2.0, -1.0]))
    np.testing.assert_array_equal(p.predict(np.array([0.0, 1.0])), [[3.5, 6.5, -2.5]] * 2)


def test_a_spec_or_object_that_cannot_be_a_predictor_is_refused_naming_it(plugins: None) -> None:
    with pytest.raises(PluginError, match=r"'bad_config'.*config_cls must be a dataclass"):
        load_plugin('bad_config')
    with pytest.raises(PluginError, match=r"'thing'.*nor a wave_predictor.registry.PredictorSpec"):
        load_plugin('thing')
