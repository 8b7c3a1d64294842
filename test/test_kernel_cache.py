"""kernel_cache: a kernel's numba cache is stale when any kernel module it can call changes."""

from __future__ import annotations

import ast
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

import hoist_rig_sim
from hoist_rig_sim import kernel_cache

PACKAGE = Path(hoist_rig_sim.__file__).resolve().parent

CALLEE = """
from numba import njit


@njit(cache=True)
def inner(x):
    return x + {increment}
"""

CALLER = """
from numba import njit

from callee import inner


@njit(cache=True)
def outer(x):
    return 10.0 * inner(x)
"""

# Registers the two modules (or not), imports the caller and reports its result and cache use.
DRIVER = """
import json
import sys
from pathlib import Path

here = Path(sys.argv[1])
sys.path.insert(0, str(here))
from hoist_rig_sim import kernel_cache

if sys.argv[2] == 'grouped':
    kernel_cache.register([here / 'callee.py', here / 'caller.py'])
import caller

value = caller.outer(1.0)
locator = caller.outer._cache._impl.locator
print(json.dumps({
    'value': value,
    'hits': sum(caller.outer.stats.cache_hits.values()),
    'locator': type(locator).__name__,
    'cache_path': caller.outer._cache.cache_path,
}))
"""


def _write_modules(directory: Path, increment: float) -> None:
    (directory / 'callee.py').write_text(CALLEE.format(increment=increment), encoding='utf-8')
    (directory / 'caller.py').write_text(CALLER, encoding='utf-8')


def _run(directory: Path, mode: str, cache_dir: Path | None) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if not k.startswith('NUMBA_CACHE')}
    if cache_dir is not None:
        env['NUMBA_CACHE_DIR'] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, '-c', DRIVER, str(directory), mode],
        capture_output=True, text=True, env=env, cwd=directory, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize('user_cache_dir', [False, True], ids=['pycache', 'NUMBA_CACHE_DIR'])
@pytest.mark.parametrize('mode', ['plain', 'grouped'])
def test_a_changed_callee_recompiles_its_caller_only_when_grouped(
    tmp_path: Path, mode: str, user_cache_dir: bool
) -> None:
    modules = tmp_path / 'modules'
    modules.mkdir()
    cache_dir = tmp_path / 'numba-cache' if user_cache_dir else None
    _write_modules(modules, increment=1.0)

    first = _run(modules, mode, cache_dir)
    again = _run(modules, mode, cache_dir)
    assert (first['value'], first['hits']) == (20.0, 0)
    assert (again['value'], again['hits']) == (20.0, 1)  # unchanged: loaded from the cache
    expected_dir = (cache_dir if cache_dir is not None else modules / '__pycache__').resolve()
    assert Path(str(again['cache_path'])).resolve().is_relative_to(expected_dir)

    _write_modules(modules, increment=2.0)  # only the callee changes
    changed = _run(modules, mode, cache_dir)
    if mode == 'plain':
        # numba's own stamp (the caller's file only): the caller's stale code with the old
        # callee inlined, loaded without an error; the hazard kernel_cache removes
        assert (changed['value'], changed['hits']) == (20.0, 1)
        assert not str(changed['locator']).startswith('Group')
    else:
        assert (changed['value'], changed['hits']) == (30.0, 0)
        expected = 'GroupUserProvidedCacheLocator' if user_cache_dir else 'GroupInTreeCacheLocator'
        assert changed['locator'] == expected


def _top_level_package_imports(path: Path) -> set[Path]:
    """The package's source files a module imports at its top level (not under TYPE_CHECKING)."""
    found = set()
    for node in ast.parse(path.read_text(encoding='utf-8')).body:
        if not isinstance(node, ast.ImportFrom) or not (node.module or '').startswith(
            'hoist_rig_sim'
        ):
            continue
        base = PACKAGE.parent.joinpath(*str(node.module).split('.'))
        for alias in node.names:
            if (base / f'{alias.name}.py').is_file():
                found.add(base / f'{alias.name}.py')
            elif base.with_suffix('.py').is_file():
                found.add(base.with_suffix('.py'))
            else:
                found.add(base / '__init__.py')
    return found


def test_every_cached_kernel_module_and_what_it_imports_is_in_the_group() -> None:
    listed = {PACKAGE / source for source in kernel_cache.PACKAGE_KERNEL_SOURCES}
    with_kernels = {
        path for path in PACKAGE.rglob('*.py') if 'cache=True' in path.read_text(encoding='utf-8')
    }
    with_kernels.discard(Path(kernel_cache.__file__).resolve())
    assert with_kernels, 'no cached kernel found in the package'
    assert with_kernels <= listed
    cache_module = Path(kernel_cache.__file__).resolve()
    for path in listed:
        imports = _top_level_package_imports(path)
        assert imports - {cache_module} <= listed, path
        if path in with_kernels:
            assert cache_module in imports, f'{path} does not import kernel_cache'


def test_the_package_kernels_are_stamped_by_their_group() -> None:
    from hoist_rig_sim.analysis import _replay_kernel
    from hoist_rig_sim.model import _kernels as model_kernels
    from hoist_rig_sim.plant import _kernels as plant_kernels
    from hoist_rig_sim.rig import _kernel as rig_kernel

    stamps = set()
    for kernel in (rig_kernel.step, model_kernels.rhs, plant_kernels.drive_step):
        locator = kernel._cache._impl.locator
        assert isinstance(locator, kernel_cache.GROUP_LOCATORS)
        stamps.add(locator.get_source_stamp())
    stamps.add(_replay_kernel.drive_run._cache._impl.locator.get_source_stamp())
    assert len(stamps) == 1  # one stamp over all the kernel sources


def test_register_names_a_missing_source(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r'absent\.py'):
        kernel_cache.register([tmp_path / 'absent.py'])
