"""The chain's packages stand without the simulator (issue 16): every module of hinf_filter,
wave_predictor and stewart_controller imports with wave_sim made unimportable (a fresh
interpreter whose import of any ``wave_sim`` module raises). The oracle and the offline tools that
use the simulator's sea model import it inside the functions that need it."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
import textwrap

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
