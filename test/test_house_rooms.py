"""The package's rooms meet through public names: no module uses another room's private names.

A room is a subpackage of hoist_rig_sim (model, plant, rig, nodes, ...) or a module at the
package's root. Private means a leading underscore (dunder names are not private). The compiled
kernels (kernel_cache.PACKAGE_KERNEL_SOURCES) are one group on purpose: numba compiles a
caller's callees into it and keys their cache on all of them, so they import each other's
kernels directly.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from hoist_rig_sim import kernel_cache

PACKAGE = Path(__file__).resolve().parents[1] / 'hoist_rig_sim'
KERNEL_GROUP = {PACKAGE / source for source in kernel_cache.PACKAGE_KERNEL_SOURCES}


def private(name: str) -> bool:
    return name.startswith('_') and not name.startswith('__')


def room_of(path: Path) -> str:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else path.stem


def modules() -> Iterator[Path]:
    yield from sorted(PACKAGE.rglob('*.py'))


@dataclass(frozen=True)
class Crossing:
    path: Path
    line: int
    what: str

    def __str__(self) -> str:
        return f'{self.path.relative_to(PACKAGE)}:{self.line}: {self.what}'


def imported_crossings(path: Path, tree: ast.Module) -> Iterator[tuple[Crossing, str]]:
    """Imports of a private module or name of another room: (crossing, module imported)."""
    room = room_of(path)
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or not (node.module or '').startswith(
            'hoist_rig_sim'
        ):
            continue
        module = node.module or ''
        parts = module.split('.')[1:]
        for alias in node.names:
            target_room = parts[0] if parts else alias.name
            names = [*parts[1:], alias.name]
            if target_room == room or not any(private(name) for name in names):
                continue
            full = module if private(parts[-1] if parts else '') else f'{module}.{alias.name}'
            yield Crossing(path, node.lineno, f'imports {module} {alias.name}'), full


def own_private_names(room: str) -> set[str]:
    """Every private name a room defines: functions, classes, attributes set on self or cls."""
    names: set[str] = set()
    for path in modules():
        if room_of(path) != room:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
    return {name for name in names if private(name)}


def foreign_modules(tree: ast.Module) -> set[str]:
    """Names bound to modules from outside the package (os, numba's caching, ...)."""
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            bound.update((alias.asname or alias.name).split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not (node.module or '').startswith(
            'hoist_rig_sim'
        ):
            bound.update(alias.asname or alias.name for alias in node.names)
    return bound


def attribute_crossings(path: Path, tree: ast.Module, own: set[str]) -> Iterator[Crossing]:
    """`thing._name` where the room does not define _name (another room's private attribute)."""
    foreign = foreign_modules(tree)
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute) or not private(node.attr) or node.attr in own:
            continue
        base = node.value
        while isinstance(base, ast.Attribute):
            base = base.value
        if isinstance(base, ast.Name) and base.id in foreign:
            continue  # a third-party or standard-library private name (os._exit, ...)
        yield Crossing(path, node.lineno, f'reads {ast.unparse(node)}')


def test_no_module_imports_another_rooms_private_names() -> None:
    found: list[str] = []
    for path in modules():
        tree = ast.parse(path.read_text())
        for crossing, module in imported_crossings(path, tree):
            target_file = PACKAGE.joinpath(*module.split('.')[1:]).with_suffix('.py')
            if not (path in KERNEL_GROUP and target_file in KERNEL_GROUP):
                found.append(str(crossing))
    assert not found, 'private names of another room imported:\n' + '\n'.join(found)


def test_the_demo_knows_the_nodes_only_by_their_executables_and_parameter_tables() -> None:
    tree = ast.parse((PACKAGE / 'tools' / 'demo.py').read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    imported |= {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    assert not {name for name in imported if name and name.startswith('hoist_rig_sim.nodes')}


def test_no_module_reads_another_rooms_private_attributes() -> None:
    rooms = {room_of(path) for path in modules()}
    own = {room: own_private_names(room) for room in rooms}
    found = [
        str(crossing)
        for path in modules()
        for crossing in attribute_crossings(path, ast.parse(path.read_text()), own[room_of(path)])
    ]
    assert not found, "another room's private attributes read:\n" + '\n'.join(found)


@pytest.mark.parametrize(
    ('source', 'expected'),
    [
        ('from hoist_rig_sim.rig import _kernel\n', ['imports hoist_rig_sim.rig _kernel']),
        (
            'from hoist_rig_sim.rig._kernel import step\n',
            ['imports hoist_rig_sim.rig._kernel step'],
        ),
        ('from hoist_rig_sim.rig import RigEngine\n', []),
    ],
)
def test_the_import_check_tells_private_from_public(
    source: str, expected: list[str], tmp_path: Path
) -> None:
    path = PACKAGE / 'tools' / 'example.py'  # a module of the tools room (not written)
    found = [crossing.what for crossing, _ in imported_crossings(path, ast.parse(source))]
    assert found == expected


def test_the_attribute_check_tells_a_rooms_own_names_from_others() -> None:
    source = 'import os\nos._exit(0)\nengine._anchor()\nself._state = 1\nthing._state\n'
    path = PACKAGE / 'tools' / 'example.py'
    found = [c.what for c in attribute_crossings(path, ast.parse(source), {'_state'})]
    assert found == ['reads engine._anchor']


RCLPY_IMPLEMENTATION = ('rclpy.impl', 'rclpy._rclpy_pybind11')


def rclpy_implementation_imports(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, module) of every import of rclpy's implementation in `tree`."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names = [node.module or '']
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found += [(node.lineno, n) for n in names if n.startswith(RCLPY_IMPLEMENTATION)]
    return found


def test_only_rclpy_internals_imports_rclpy_s_implementation() -> None:
    """The private implementation module of rclpy is used in hoist_rig_sim.rclpy_internals only."""
    crossings = [
        f'{path.relative_to(PACKAGE)}:{line}: {module}'
        for path in modules()
        if path != PACKAGE / 'rclpy_internals.py'
        for line, module in rclpy_implementation_imports(ast.parse(path.read_text()))
    ]
    assert not crossings, '\n'.join(crossings)
    own = rclpy_implementation_imports(ast.parse((PACKAGE / 'rclpy_internals.py').read_text()))
    assert own, 'the check finds the one import there is'
