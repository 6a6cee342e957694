"""The chain's packages stand without the simulator (issue 16): every module of hinf_filter,
wave_predictor and stewart_controller imports with wave_sim made unimportable (a fresh
interpreter whose import of any ``wave_sim`` module raises), no statement of theirs imports
wave_sim or wave_bringup (not even inside a function), and their package.xml does not depend on
either. The oracle lives in wave_sim (a plugin); the offline tools take the simulator's sea model
as an argument (wave_bringup.offline hands it in)."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PACKAGES = ('hinf_filter', 'wave_predictor', 'stewart_controller')


def _modules() -> list[str]:
    import importlib

    out = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        out.append(pkg)
        out += [m.name for m in pkgutil.walk_packages(mod.__path__, prefix=f'{pkg}.')]
    return sorted(out)


@pytest.mark.parametrize('package', PACKAGES)
def test_every_module_of_the_chain_imports_without_wave_sim(package: str) -> None:
    modules = [m for m in _modules() if m == package or m.startswith(package + '.')]
    assert len(modules) > 3  # the walk found the package's modules
    code = textwrap.dedent(
        f"""
        import importlib, importlib.abc, sys

        class NoWaveSim(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name == 'wave_sim' or name.startswith('wave_sim.'):
                    raise ImportError(f'wave_sim is made unimportable ({{name}})')
                return None

        sys.meta_path.insert(0, NoWaveSim())
        failed = []
        for m in {modules!r}:
            try:
                importlib.import_module(m)
            except Exception as exc:
                failed.append(f'{{m}}: {{type(exc).__name__}}: {{exc}}')
        assert not any(k.startswith('wave_sim') for k in sys.modules), 'wave_sim got imported'
        print('\\n'.join(failed))
        sys.exit(1 if failed else 0)
        """
    )
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


SRC = Path(__file__).resolve().parents[1] / 'ros_ws' / 'src'


@pytest.mark.parametrize('package', PACKAGES)
def test_no_statement_of_the_chain_imports_the_simulator_or_the_bringup(package: str) -> None:
    """Source and tests alike, function bodies included (a lazy import is still a dependency),
    except the tests that use wave_sim's oracle through ``pytest.importorskip`` (they skip
    without it)."""
    found = []
    files = sorted((SRC / package).rglob('*.py'))
    assert len(files) > 3
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                if name.split('.')[0] in ('wave_sim', 'wave_bringup'):
                    found.append(f'{path.relative_to(SRC)}:{node.lineno}: {name}')
    test_uses = [f for f in found if '/test/' in f]
    assert [f for f in found if f not in test_uses] == []
    for f in test_uses:  # the tests' own: each file guards them with importorskip
        path = SRC / f.split(':')[0]
        assert "pytest.importorskip('wave_sim" in path.read_text(), f


@pytest.mark.parametrize('package', PACKAGES)
def test_the_chain_s_package_manifests_do_not_depend_on_the_simulator(package: str) -> None:
    xml = (SRC / package / 'package.xml').read_text()
    assert '<name>' + package + '</name>' in xml
    for other in ('wave_sim', 'wave_bringup'):
        assert f'>{other}<' not in xml, f'{package}/package.xml depends on {other}'
