"""The import graph of the project's packages (issue 17): no cycle among their modules, and each
package imports only the packages its docstring allows (function bodies included: a lazy import
is still a dependency). Read from the source with ``ast``, so nothing is imported."""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'ros_ws' / 'src'
PACKAGES = (
    'wavecomp_common',
    'stewart_controller',
    'hinf_filter',
    'wave_predictor',
    'wave_sim',
    'wave_bringup',
)
#: package -> the project packages it may import (its package docstring says the same)
ALLOWED = {
    'wavecomp_common': set(),
    'stewart_controller': {'wavecomp_common'},
    'hinf_filter': {'wavecomp_common'},
    'wave_predictor': {'wavecomp_common'},
    'wave_sim': {'wavecomp_common', 'stewart_controller', 'wave_predictor'},
    'wave_bringup': set(PACKAGES) - {'wave_bringup'},
}
#: modules of wave_sim that may import wave_predictor (the oracle is a predictor plugin)
WAVE_SIM_TO_PREDICTOR = {'wave_sim.oracle'}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((SRC / pkg / pkg).rglob('*.py')):
            parts = path.relative_to(SRC / pkg).with_suffix('').parts
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            out[name] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path, top_level_only: bool) -> set[str]:
    """Project modules ``name`` imports (a ``from pkg import sub`` names the submodule)."""
    tree = ast.parse(path.read_text(), str(path))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    is_pkg = path.name == '__init__.py'
    found: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:  # relative: resolve against this module's package
                pkg = name.split('.') if is_pkg else name.split('.')[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = '.'.join([*pkg, base] if base else pkg)
            targets = [f'{base}.{a.name}' for a in node.names] + [base]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:  # 'pkg.mod.attr' -> 'pkg.mod'
                t = t.rpartition('.')[0]
            if t and t != name:
                found.add(t)
    return found


def test_the_walk_finds_every_package() -> None:
    assert {m.split('.')[0] for m in MODULES} == set(PACKAGES)
    assert len(MODULES) > 60


def test_no_import_cycle_among_the_project_s_modules() -> None:
    """Every import, lazy ones included (the issue's two cycles, bench <-> cli and graph ->
    orchestrator -> monitor -> graph, closed through function-level imports: this test finds both
    on the tree before issue 17). A package's ``__init__`` importing its submodules is an edge."""
    graph = {name: _imports(name, path, top_level_only=False) for name, path in MODULES.items()}
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        pytest.fail(f'import cycle: {" -> ".join(exc.args[1])}')


@pytest.mark.parametrize('package', PACKAGES)
def test_each_package_imports_only_what_it_may(package: str) -> None:
    bad = []
    for name, path in MODULES.items():
        if name.split('.')[0] != package:
            continue
        for target in _imports(name, path, top_level_only=False):
            other = target.split('.')[0]
            if other == package or other in ALLOWED[package]:
                if other == 'wave_predictor' and package == 'wave_sim':
                    if name not in WAVE_SIM_TO_PREDICTOR:
                        bad.append(f'{name} -> {target} (only {WAVE_SIM_TO_PREDICTOR})')
                continue
            bad.append(f'{name} -> {target}')
    assert bad == []


def test_every_import_inside_a_function_says_why_it_is_lazy() -> None:
    """A deliberate lazy import carries ``# lazy: <reason>`` on its statement (issue 17: imports
    inside functions hid real dependencies); the others belong at module level."""
    unexplained = []
    for name, path in MODULES.items():
        lines = path.read_text().splitlines()
        for fn in ast.walk(ast.parse('\n'.join(lines), str(path))):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    text = '\n'.join(lines[node.lineno - 1 : node.end_lineno])
                    if '# lazy:' not in text:
                        unexplained.append(f'{name}:{node.lineno}')
    assert unexplained == []


@pytest.mark.parametrize(
    'module', ['wave_predictor', 'wave_bringup', 'wave_bringup.offline', 'wave_bringup.cli']
)
def test_blas_runs_one_thread_in_the_tools_and_nodes(module: str) -> None:
    """Importing the predictor package or the tools pins OpenBLAS to one thread before numpy
    loads (tiny matrices: a second thread only contends); read back from OpenBLAS itself."""
    import os
    import subprocess
    import sys

    code = (
        f'import ctypes, glob, os, sys\nimport {module}\nimport numpy\n'
        "libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), '..', 'numpy.libs', '*openblas*'))\n"
        'lib = ctypes.CDLL(libs[0])\n'
        "f = next(getattr(lib, n) for n in ('scipy_openblas_get_num_threads64_', "
        "'openblas_get_num_threads64_', 'openblas_get_num_threads') if hasattr(lib, n))\n"
        'print(f())\n'
    )
    import glob

    import numpy

    libs = glob.glob(
        os.path.join(os.path.dirname(numpy.__file__), '..', 'numpy.libs', '*openblas*')
    )
    if not libs:
        pytest.skip(
            "numpy without its wheel's bundled OpenBLAS: nothing to read the thread count from"
        )
    if (os.cpu_count() or 1) < 2:
        pytest.skip('one core: OpenBLAS starts one thread anyway, so the pin cannot be seen')
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_NUM_THREADS'}
    out = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == '1', out.stderr
