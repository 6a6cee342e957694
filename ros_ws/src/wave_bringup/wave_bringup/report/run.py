"""What a report is drawn from: a run directory's resolved config, lead time, series and metrics.

:func:`run_config` re-parses ``RUN_DIR/config.yaml`` into an ExperimentConfig (keys this version
of the code does not know are dropped and named); :func:`load_run` adds the controller lead time
by cause, the recorded series (:func:`wave_bringup.series.load_series`, from ``series.npz`` or the
bag) and the saved ``metrics.json``.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wave_bringup.config import ExperimentConfig, build_config
from wave_bringup.graph import lead_time_parts
from wave_bringup.series import load_series
from wavecomp_common.config import ConfigError


class ReportError(RuntimeError):
    """The run directory cannot be reported (no bag, no config)."""


@dataclasses.dataclass
class RunData:
    """What a report is drawn from: the run's config, lead time, series and saved metrics."""

    run_dir: Path
    cfg: Any  # wave_bringup.config.ExperimentConfig
    lead_parts: dict[str, float]  # the controller lead time τ by cause [s]
    series: dict[str, np.ndarray]  # wave_bringup.series.load_series
    saved_metrics: dict[str, Any]  # metrics.json (sim stats, wall time), may be {}
    run_id: str
    notes: list[str]

    @property
    def lead_s(self) -> float:
        """Controller lead time τ [s]."""
        return float(sum(self.lead_parts.values()))

    @property
    def input_delay_s(self) -> float:
        """Delay of the predictor's input behind the true deck (sensor + filter) [s]."""
        return float(
            self.lead_parts.get('sensor_delay_s', 0.0) + self.lead_parts.get('filter_delay_s', 0.0)
        )


def _known_keys(
    cls: type, data: Mapping[str, Any], path: str, dropped: list[str]
) -> dict[str, Any]:
    """``data`` restricted to the fields of config dataclass ``cls`` (recursively); drops logged."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for k, v in data.items():
        if k not in fields:
            dropped.append(f'{path}{k}')
            continue
        f = fields[k]
        if f.metadata.get('section') and isinstance(v, Mapping):
            out[k] = _known_keys(typing.get_type_hints(cls)[k], v, f'{path}{k}.', dropped)
        else:
            out[k] = v
    return out


def run_config(run_dir: Path) -> tuple[Any, dict[str, Any], list[str]]:
    """(ExperimentConfig, the ``_resolved`` block, notes) of ``run_dir/config.yaml``.

    Keys this version of the code does not know (a run made by another version) are dropped
    and named in the notes; a missing ``config.yaml`` is an error (the report needs the sea,
    the limits and the warm-up).
    """
    if not Path(run_dir).is_dir():
        msg = f'{run_dir} is not a run directory'
        raise ReportError(msg)
    path = Path(run_dir) / 'config.yaml'
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        msg = f'{path} not found: a report needs the run\'s resolved config'
        raise ReportError(msg) from None
    resolved = dict(raw.pop('_resolved', {}) or {})
    notes: list[str] = []
    try:  # a past run: its record may be gone or moved (it was checked when the run started)
        cfg = build_config(raw, check_record=False)
    except ConfigError as exc:
        dropped: list[str] = []
        cfg = build_config(_known_keys(ExperimentConfig, raw, '', dropped), check_record=False)
        notes.append(f'config.yaml: {exc}; ignored unknown keys: {", ".join(dropped) or "none"}')
    return cfg, resolved, notes


def load_run(run_dir: Path, use_cache: bool = True) -> RunData:
    """Config, lead time, series (from the cache or the bag) and saved metrics of a run."""
    run_dir = Path(run_dir)
    cfg, resolved, notes = run_config(run_dir)
    parts = resolved.get('lead_time_parts_s')
    lead = (
        {str(k): float(v) for k, v in parts.items()}
        if isinstance(parts, Mapping)
        else lead_time_parts(cfg)
    )
    try:
        series = load_series(run_dir, use_cache=use_cache)
    except Exception as exc:  # noqa: BLE001 - SeriesError, a damaged cache, a damaged bag
        msg = f'{run_dir}: cannot read the recorded series: {exc}'
        raise ReportError(msg) from exc
    try:
        saved = json.loads((run_dir / 'metrics.json').read_text())
    except (OSError, ValueError):
        saved = {}
    run_id = str(resolved.get('run_id') or saved.get('run_id') or run_dir.name)
    return RunData(run_dir, cfg, lead, series, saved, run_id, notes)
