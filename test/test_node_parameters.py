"""The registry of the nodes' parameter tables: ROS-free, what the nodes declare, resolving."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hoist_rig_sim import node_parameters
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.nodes import mcap_recorder, rig_simulator, signal_generator, vfd_controller

NODES = {
    'rig_simulator': rig_simulator,
    'vfd_controller': vfd_controller,
    'signal_generator': signal_generator,
    'mcap_recorder': mcap_recorder,
}


def run_python(code: str) -> str:
    """What a fresh interpreter prints running `code` (it must succeed)."""
    result = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, check=False, timeout=120
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_every_table_loads_without_ros() -> None:
    smallest = run_python(
        'import sys\n'
        'from hoist_rig_sim import node_parameters\n'
        'sizes = [len(node_parameters.table(n)) for n in node_parameters.NODE_NAMES]\n'
        "assert not [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')]\n"
        'print(min(sizes))\n'
    )
    assert int(smallest) > 0


def test_the_recorders_table_does_not_import_the_rope_model() -> None:
    imported = run_python(
        'import sys\n'
        'from hoist_rig_sim import node_parameters\n'
        "node_parameters.table('mcap_recorder')\n"
        "print(sorted(m for m in sys.modules if m.startswith(('hoist_rig_sim.rig', 'numba'))))\n"
    )
    assert imported == '[]'


@pytest.mark.parametrize('name', node_parameters.NODE_NAMES)
def test_each_node_declares_exactly_its_table(name: str) -> None:
    declared = [(s.name, s.default, s.read_only) for s in NODES[name].PARAMETERS]
    table = [(s.name, s.default, s.read_only) for s in node_parameters.table(name)]
    assert declared == table


def test_a_name_that_is_no_node_is_refused_naming_the_nodes() -> None:
    with pytest.raises(ValueError, match=r"no parameter table for 'demo'.*rig_simulator"):
        node_parameters.table('demo')


def test_resolve_gives_the_defaults_the_given_values_checked_and_ignores_other_names() -> None:
    table = node_parameters.table('vfd_controller')
    values = node_parameters.resolve(table, {'cycles': 3, 'pause': 2, 'not.a.parameter': 1})
    assert values['cycles'] == 3
    assert values['pause'] == 2.0 and isinstance(values['pause'], float)  # an integer for a double
    assert values['profile'] == next(s.default for s in table if s.name == 'profile')
    assert 'not.a.parameter' not in values
    assert list(values) == [s.name for s in table]


def test_resolve_refuses_a_bad_value_naming_it() -> None:
    with pytest.raises(ParameterError, match='cycles'):
        node_parameters.resolve(node_parameters.table('vfd_controller'), {'cycles': -1})


def test_resolve_refuses_a_renamed_parameter_naming_the_new_name() -> None:
    with pytest.raises(ParameterError, match=r'lockstep is now lockstep\.enabled'):
        node_parameters.resolve(node_parameters.table('rig_simulator'), {'lockstep': True})


def test_read_only_parameters_are_marked_in_the_tables() -> None:
    read_only = {s.name for s in node_parameters.table('rig_simulator') if s.read_only}
    assert {'lockstep.enabled', 'record.bag_path', 'allow_multiple_rigs'} <= read_only
    assert 'markers.exaggeration' not in read_only and 'car.mass' not in read_only
