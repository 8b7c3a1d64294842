"""msg_docs/ documents every parameter and topic of every node, as the code declares them."""

from __future__ import annotations

import importlib
from pathlib import Path
import pkgutil
import re
from types import ModuleType

import pytest

import hoist_rig_sim.nodes
from hoist_rig_sim.nodes._rig_parameters import rig_parameter_specs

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
    shared = {spec.name for spec in rig_parameter_specs()}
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


def test_shared_parameter_defaults_in_the_docs_are_the_code_defaults() -> None:
    rows = re.findall(
        r'^\| `([^`]+)` \| \w+ \| `?([^|`]+?)`? \|',
        (MSG_DOCS / 'shared_parameters.md').read_text(),
        re.MULTILINE,
    )
    documented = dict(rows)
    for spec in rig_parameter_specs():
        value = documented[spec.name]
        if isinstance(spec.default, str):
            assert value == spec.default
        else:
            assert float(value) == pytest.approx(spec.default), spec.name
