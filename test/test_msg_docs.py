"""msg_docs/ documents every parameter and topic of every node, as the code declares them."""

from __future__ import annotations

import importlib
from pathlib import Path
import pkgutil
import re
from types import ModuleType

import pytest

from hoist_rig_sim.model.parameters import RIG_SCHEMAS
from hoist_rig_sim.model.schema import ParameterSchema
import hoist_rig_sim.nodes
from hoist_rig_sim.tools.offline import OPTION_SCHEMAS

REPO = Path(__file__).resolve().parents[1]
MSG_DOCS = REPO / 'msg_docs'

NODE_MODULES = [
    module.name
    for module in pkgutil.iter_modules(hoist_rig_sim.nodes.__path__)
    if not module.name.startswith('_')
]


def documented_names(text: str) -> set[str]:
    """Names in the first column of the markdown tables, written as `name`."""
    return set(re.findall(r'^\| `([^`]+)`', text, re.MULTILINE))


def node_module(name: str) -> ModuleType:
    return importlib.import_module(f'hoist_rig_sim.nodes.{name}')


@pytest.mark.parametrize('name', NODE_MODULES)
def test_every_declared_parameter_is_documented(name: str) -> None:
    module = node_module(name)
    if not hasattr(module, 'PARAMETERS'):
        pytest.skip(f'{name} declares no parameters yet')
    text = (MSG_DOCS / f'{module.NODE_NAME}.md').read_text()
    declared = {spec.name for spec in module.PARAMETERS}
    shared = {spec.name for spec in RIG_SCHEMAS}
    documented = documented_names(text)
    if shared & declared:
        documented |= documented_names((MSG_DOCS / 'shared_parameters.md').read_text())
    missing = sorted(declared - documented)
    assert not missing, f'msg_docs/{module.NODE_NAME}.md lacks {missing}'


@pytest.mark.parametrize('name', NODE_MODULES)
def test_every_topic_constant_is_documented(name: str) -> None:
    module = node_module(name)
    if not hasattr(module, 'NODE_NAME'):
        pytest.skip(f'{name} is not built yet')
    text = (MSG_DOCS / f'{module.NODE_NAME}.md').read_text()
    topics = {value for key, value in vars(module).items() if key.endswith('_TOPIC')}
    missing = sorted(topic for topic in topics if f'`{topic}`' not in text)
    assert not missing, f'msg_docs/{module.NODE_NAME}.md lacks topics {missing}'


def parameter_rows(text: str) -> dict[str, dict[str, str]]:
    """Rows of the parameter tables that have a range column: name -> {column: cell}."""
    rows: dict[str, dict[str, str]] = {}
    header: list[str] = []
    for line in text.splitlines():
        if not line.startswith('|'):
            header = []
            continue
        escaped = line.strip().strip('|').replace('\\|', '\x00')  # \| is a | inside a cell
        cells = [cell.replace('\x00', '|').strip() for cell in escaped.split('|')]
        if cells[0] == 'name':
            header = cells
        elif header and 'range' in header and cells[0].startswith('`'):
            rows[cells[0].strip('`')] = dict(zip(header, cells, strict=False))
    return rows


def number(text: str) -> float:
    """A number as the docs write it: 1e-4, 100, 2^31 - 1."""
    assert re.fullmatch(r'[-+0-9.e^ ]+', text), text
    return float(eval(text.replace('^', '**')))  # digits and operators only


def documented_range(cell: str) -> tuple[float | None, float | None, tuple[str, ...], bool]:
    """(minimum, maximum, choices, exclusive minimum) of a cell: [a, b], (a, b], >= a, > a, -."""
    cell = cell.replace('`', '')
    if match := re.fullmatch(r'([\[(])([^,]+), ([^\]]+)\]', cell):
        return number(match[2]), number(match[3]), (), match[1] == '('
    if match := re.fullmatch(r'(>=?) (.+)', cell):
        return number(match[2]), None, (), match[1] == '>'
    if cell in ('-', '', 'not empty'):
        return None, None, (), False
    return None, None, tuple(part.strip() for part in re.split(r'[,|]', cell)), False


def declared_specs() -> list[tuple[str, object]]:
    """(doc file, spec) of every parameter every node declares."""
    pairs = []
    for name in NODE_MODULES:
        module = node_module(name)
        for spec in getattr(module, 'PARAMETERS', ()):
            pairs.append((f'{module.NODE_NAME}.md', spec))
    return pairs


@pytest.mark.parametrize(('doc', 'spec'), declared_specs(), ids=lambda x: getattr(x, 'name', x))
def test_documented_type_range_and_unit_are_the_schemas(doc, spec) -> None:
    rows = parameter_rows((MSG_DOCS / doc).read_text())
    rows |= {
        name: row
        for name, row in parameter_rows((MSG_DOCS / 'shared_parameters.md').read_text()).items()
        if name not in rows
    }
    if spec.name not in rows:
        pytest.skip(f'{spec.name} is documented in a table without a range column')
    assert_row_is_the_schema(rows[spec.name], spec)


def assert_row_is_the_schema(row: dict[str, str], spec: ParameterSchema) -> None:
    assert row['type'] == spec.type_name
    minimum, maximum, choices, exclusive = documented_range(row['range'])
    assert choices == spec.choices
    assert (row['range'] == 'not empty') == (not spec.allow_empty)
    assert minimum == (None if spec.minimum is None else pytest.approx(spec.minimum))
    assert maximum == (None if spec.maximum is None else pytest.approx(spec.maximum))
    assert exclusive == spec.exclusive_minimum
    if spec.unit:
        assert row['unit'] == (spec.unit if spec.unit != '1' else '-') or row['unit'] == spec.unit


@pytest.mark.parametrize('option', OPTION_SCHEMAS)
def test_offline_options_are_documented_with_their_schemas_ranges(option: str) -> None:
    rows = parameter_rows((MSG_DOCS / 'offline.md').read_text())
    assert option in rows, f'msg_docs/offline.md lacks {option}'
    assert_row_is_the_schema(rows[option], OPTION_SCHEMAS[option])


def test_shared_parameter_defaults_in_the_docs_are_the_code_defaults() -> None:
    rows = re.findall(
        r'^\| `([^`]+)` \| \w+ \| `?([^|`]+?)`? \|',
        (MSG_DOCS / 'shared_parameters.md').read_text(),
        re.MULTILINE,
    )
    documented = dict(rows)
    for spec in RIG_SCHEMAS:
        value = documented[spec.name]
        if isinstance(spec.default, str):
            assert value == spec.default
        else:
            assert float(value) == pytest.approx(spec.default), spec.name
