"""Where a run ran and with which code: the ``code_version`` and ``executor`` of metrics.json.

``code_version`` is what ``wavecomp compare --resume`` compares before it reuses a finished run:
the git commit of the checkout the packages are imported from and whether its tracked files were
modified (``git status --porcelain --untracked-files=no``: run directories and other untracked
files do not count) with, when they were, a hash of the modifications (``git diff HEAD``), so that
two different edits of one commit are not taken for the same code; or, where the packages are not
in a git work tree (an installed wheel, a colcon ``install/``), the version of each package.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import shutil
import subprocess
from pathlib import Path
from typing import Any

#: the project's packages, whose versions stand for the code where there is no git checkout
PACKAGES = (
    'wavecomp_common',
    'wave_sim',
    'hinf_filter',
    'wave_predictor',
    'stewart_controller',
    'wave_bringup',
)
#: a plain ``wavecomp run`` (a campaign task sets its own, e.g. ``{'engine': 'dask', 'worker': ...}``)
LOCAL_EXECUTOR = {'engine': 'local'}


def _git(cwd: Path, *args: str) -> str | None:
    git = shutil.which('git')
    if git is None:
        return None
    try:
        res = subprocess.run(
            [git, *args], cwd=cwd, capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


@functools.cache
def code_version() -> dict[str, Any]:
    """``{'git_commit': <40 hex>, 'git_dirty': bool[, 'git_diff_sha256': <16 hex>]}``, else
    ``{'packages': {name: version}}``."""
    here = Path(__file__).resolve().parent
    commit = _git(here, 'rev-parse', 'HEAD')
    if commit:
        status = _git(here, 'status', '--porcelain', '--untracked-files=no')
        out: dict[str, Any] = {'git_commit': commit, 'git_dirty': bool(status)}
        if status:
            diff = _git(here, 'diff', 'HEAD') or ''
            out['git_diff_sha256'] = hashlib.sha256(diff.encode()).hexdigest()[:16]
        return out
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = 'unknown'
    return {'packages': versions}
