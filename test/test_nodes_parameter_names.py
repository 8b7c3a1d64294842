"""Every node's parameters survive `ros2 param dump` and YAML: names form a tree, values stay.

Reproductions of issue 16: `ros2 param dump /rig_simulator` crashed because `lockstep` was a
parameter and the namespace of `lockstep.period` (a nested YAML params file cannot hold both);
`-p waveform:=off` was refused as `waveform must be a string, got False` (YAML reads off as a
bool), as were `gate.mode off` and `on`.
"""

from __future__ import annotations

from collections.abc import Iterator
import importlib
from pathlib import Path
import pkgutil
import re
import signal
import subprocess
from types import ModuleType
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_support import GraphProbe, installed_executable, output_lines, run_installed
import yaml

import hoist_rig_sim
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import enumerated_schemas
from hoist_rig_sim.nodes import mcap_recorder, rig_simulator, signal_generator, vfd_controller
from hoist_rig_sim.nodes._params import SchemaCheckedNode, declare_parameters

NODES: dict[str, ModuleType] = {
    module.NODE_NAME: module
    for module in (rig_simulator, vfd_controller, signal_generator, mcap_recorder)
}
SERVICE_TIMEOUT_S = 120.0  # the simulator's first start may compile its kernels
# What YAML 1.2's core schema reads as anything but a string (PyYAML reads YAML 1.1).
YAML_12_NOT_STRINGS = re.compile(
    r'null|Null|NULL|~|true|True|TRUE|false|False|FALSE'
    r'|[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+'
    r'|[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?'
    r'|[-+]?\.(inf|Inf|INF)|\.nan|\.NaN|\.NAN'
)


def nested(values: dict[str, Any]) -> dict[str, Any]:
    """Dotted names as nested maps, as `ros2 param dump` writes them (it fails on a clash)."""
    tree: dict[str, Any] = {}
    for name, value in sorted(values.items()):
        *path, leaf = name.split('.')
        branch = tree
        for part in path:
            branch = branch.setdefault(part, {})
            assert isinstance(branch, dict), f'{name}: {part} is a parameter and a namespace'
        assert leaf not in branch, f'{name} is a parameter and a namespace'
        branch[leaf] = value
    return tree


@pytest.mark.parametrize('node', sorted(NODES))
def test_no_parameter_name_is_also_the_namespace_of_others(node: str) -> None:
    names = [spec.name for spec in NODES[node].PARAMETERS] + ['use_sim_time']
    clashes = sorted(name for name in names if any(o.startswith(name + '.') for o in names))
    assert not clashes
    assert nested(dict.fromkeys(names, 0))  # the tree a nested params file holds


# -- a dumped params file starts the node with the same values ---------------------------------

# Values away from the defaults, so that a params file that were not read would show.
NON_DEFAULT: dict[str, dict[str, str]] = {
    'rig_simulator': {
        'lockstep.enabled': 'true',
        'lockstep.period': '0.02',
        'lockstep.on_timeout': 'stop',
        'lockstep.timeout': '600.0',
        'model.modes': '6',
        'model.nonlinearity': 'kirchhoff',
        'exciter.input_hold': 'zero',
    },
    'vfd_controller': {
        'lockstep.enabled': 'true',
        'autostart': 'false',
        'cycles': '3',
        'profile': 's_curve',
    },
    'signal_generator': {
        'waveform': 'none',
        'gate.mode': 'never',
        'frequency': '7.5',
        'lockstep.enabled': 'true',
    },
    'mcap_recorder': {'compression': 'lz4', 'metadata_version': '8', 'scenario': 'dump test'},
}


def parameter_values(probe: GraphProbe, node: str) -> dict[str, Any]:
    """Every parameter of `node` through its parameter services, as `ros2 param dump` reads."""
    from rcl_interfaces.srv import GetParameters, ListParameters

    lister: Any = probe.node.create_client(ListParameters, f'{node}/list_parameters')
    getter: Any = probe.node.create_client(GetParameters, f'{node}/get_parameters')
    assert lister.wait_for_service(timeout_sec=SERVICE_TIMEOUT_S), f'{node} did not start'
    assert getter.wait_for_service(timeout_sec=10.0)
    names = list(call(probe, lister, ListParameters.Request()).result.names)
    answer = call(probe, getter, GetParameters.Request(names=names))
    probe.node.destroy_client(lister)
    probe.node.destroy_client(getter)
    return {
        name: parameter_value_to_python(value)
        for name, value in zip(names, answer.values, strict=True)
    }


def call(probe: GraphProbe, client: Any, request: Any, tries: int = 3) -> Any:
    """The answer of a read-only service, asked again if none came within 5 s.

    A service shows as available once its request reader has matched the client; a response
    sent before the server's response writer has matched the client's reader is lost (seen in
    CI with both cores loaded), so an unanswered request is sent again.
    """
    for _ in range(tries):
        future = client.call_async(request)
        probe.executor.spin_until_future_complete(future, timeout_sec=5.0)
        if future.result() is not None:
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f'{client.srv_name} did not answer {tries} requests in 5 s each')


def run_until_dumped(
    node: str, args: list[str], env: dict[str, str], probe: GraphProbe
) -> dict[str, Any]:
    """Start `node` with `args`, read all its parameters, stop it (it must exit 0)."""
    process = subprocess.Popen(
        [str(installed_executable(node)), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        values = parameter_values(probe, f'/{node}')
    finally:
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=20.0)
    assert process.returncode == 0, output
    return values


@pytest.mark.parametrize('node', sorted(NODES))
def test_a_nested_params_file_dumped_from_a_node_starts_it_with_the_same_values(
    node: str, ros_env: dict[str, str], tmp_path: Path
) -> None:
    overrides = dict(NON_DEFAULT[node])
    if node == 'mcap_recorder':
        overrides['bag_path'] = str(tmp_path / 'bag')
    first = ['--ros-args'] + [a for n, v in overrides.items() for a in ('-p', f'{n}:={v}')]
    with GraphProbe() as probe:
        dumped = run_until_dumped(node, first, ros_env, probe)
        params_file = tmp_path / 'dump.yaml'
        params_file.write_text(yaml.dump({f'/{node}': {'ros__parameters': nested(dumped)}}))
        if node == 'mcap_recorder':  # the recorder writes a new bag: the first one goes
            subprocess.run(['rm', '-r', overrides['bag_path']], check=True)
        again = run_until_dumped(
            node, ['--ros-args', '--params-file', str(params_file)], ros_env, probe
        )
    for name, value in overrides.items():
        assert str(dumped[name]).lower() == value.lower(), name  # the first start took them
    assert again == dumped


def test_the_old_lockstep_name_is_refused_naming_the_new_one(ros_env: dict[str, str]) -> None:
    result = run_installed('vfd_controller', '--ros-args', '-p', 'lockstep:=true', env=ros_env)
    assert result.returncode == 1
    assert 'lockstep is now lockstep.enabled' in ' '.join(output_lines(result))


# -- no enumerated value is one that YAML reads as anything but a string -----------------------


def every_schema_module() -> list[str]:
    """Import every module of the package, so that each enumerated schema is registered."""
    names = [
        info.name
        for info in pkgutil.walk_packages(hoist_rig_sim.__path__, 'hoist_rig_sim.')
        if not info.name.endswith('.testing')
    ]
    for name in names:
        importlib.import_module(name)
    return names


def enumerated_values() -> list[tuple[str, str]]:
    every_schema_module()
    declared = [spec for module in NODES.values() for spec in module.PARAMETERS if spec.choices]
    pairs = {(s.name, choice) for s in enumerated_schemas() + declared for choice in s.choices}
    return sorted(pairs)


def test_the_registry_holds_the_enumerated_schemas_of_nodes_plans_and_tools() -> None:
    names = {name for name, _ in enumerated_values()}
    assert {'waveform', 'gate.mode', 'model.nonlinearity', 'plan.type', 'compression'} <= names
    assert {'exciter.input_hold', 'lockstep.on_timeout', 'profile'} <= names


@pytest.mark.parametrize(('name', 'value'), enumerated_values())
def test_every_enumerated_value_stays_a_string_in_yaml(name: str, value: str) -> None:
    assert yaml.safe_load(value) == value, f'{name}: YAML 1.1 reads {value} as no string'
    assert yaml.safe_load(f'{name}: {value}') == {name: value}
    assert not YAML_12_NOT_STRINGS.fullmatch(value), f'{name}: YAML 1.2 reads {value} so'


@pytest.fixture
def context(ros_env: dict[str, str]) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def declared_with(context: Context, node: str, argument: str) -> Node:
    """A node named `node` that declares `node`'s parameters with `-p ARGUMENT`, as it starts."""
    plain = Node(node, context=context, cli_args=['--ros-args', '-p', argument])
    try:
        declare_parameters(plain, NODES[node].PARAMETERS)
    except BaseException:
        plain.destroy_node()
        raise
    return plain


NODE_CHOICES = [
    (node, spec.name, choice)
    for node, module in sorted(NODES.items())
    for spec in module.PARAMETERS
    for choice in spec.choices
]


@pytest.mark.parametrize(('node', 'name', 'value'), NODE_CHOICES)
def test_every_enumerated_value_is_accepted_through_p(
    context: Context, node: str, name: str, value: str
) -> None:
    plain = declared_with(context, node, f'{name}:={value}')
    assert plain.get_parameter(name).value == value
    plain.destroy_node()


OLD_VALUES = [
    ('signal_generator', 'waveform', 'off', 'none'),
    ('signal_generator', 'gate.mode', 'off', 'never'),
    ('signal_generator', 'gate.mode', 'on', 'always'),
]


@pytest.mark.parametrize(('node', 'name', 'old', 'new'), OLD_VALUES)
def test_an_old_bool_looking_value_is_refused_naming_the_new_one(
    context: Context, node: str, name: str, old: str, new: str
) -> None:
    for text in (old, f"'{old}'"):  # a bool for YAML, and the old word as a string
        with pytest.raises(ParameterError, match=f"{name} value '{old}' is now '{new}'"):
            declared_with(context, node, f'{name}:={text}')
    checked = SchemaCheckedNode(f'{node}_at_run_time', context=context)
    checked.declare_checked(NODES[node].PARAMETERS)
    for value in (yaml.safe_load(old), old):  # `ros2 param set` parses its value as YAML
        (result,) = checked.set_parameters([Parameter(name, value=value)])
        assert not result.successful and f'write {new}' in result.reason
    checked.destroy_node()


def test_the_generator_started_with_off_says_to_write_none(ros_env: dict[str, str]) -> None:
    result = run_installed('signal_generator', '--ros-args', '-p', 'waveform:=off', env=ros_env)
    assert result.returncode == 1
    line = ' '.join(output_lines(result))
    assert "waveform value 'off' is now 'none' (YAML reads a bare off as false)" in line
