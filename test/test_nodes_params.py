"""Run-time parameter changes are refused with the schema's line, as at start-up.

rclpy checks a descriptor's range before any on-set-parameters callback and refuses with its
own words; `SchemaCheckedNode` checks the schema first. Both are shown here on a small node in
this process (no real-time work), with the schemas the nodes declare.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from hoist_rig_sim.model.parameters import PARAMETER_SCHEMAS
from hoist_rig_sim.nodes._params import ParameterSpec, SchemaCheckedNode, declare_parameters

SPECS = (
    ParameterSpec.from_schema(PARAMETER_SCHEMAS['gravity']),
    ParameterSpec.from_schema(PARAMETER_SCHEMAS['model.modes']),
    ParameterSpec.from_schema(PARAMETER_SCHEMAS['model.nonlinearity']),
    ParameterSpec('fixed', 1.0, 'a read-only double', 0.0, 2.0, unit='s', read_only=True),
)
GRAVITY_REFUSAL = 'gravity must be within [0.1, 30] m/s^2, got 1000'


class Checked(SchemaCheckedNode):
    def __init__(self, context: Context) -> None:
        super().__init__('checked', context=context)
        self.declare_checked(SPECS)
        self.seen: list[list[Parameter]] = []
        self.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters: list[Parameter]):
        from rcl_interfaces.msg import SetParametersResult

        self.seen.append(parameters)
        return SetParametersResult(successful=True)


@pytest.fixture
def context(ros_env: dict[str, str]) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def test_rclpy_alone_refuses_a_range_with_its_own_words_before_the_callbacks(
    context: Context,
) -> None:
    node = Node('plain', context=context)
    declare_parameters(node, SPECS)
    called: list[object] = []
    node.add_on_set_parameters_callback(lambda parameters: called.append(parameters))
    (result,) = node.set_parameters([Parameter('gravity', value=1000.0)])
    node.destroy_node()
    assert not result.successful
    assert 'out of range' in result.reason and GRAVITY_REFUSAL not in result.reason
    assert called == []  # the callback never saw it: it cannot give the schema's reason


def test_a_live_refusal_is_the_start_up_line_through_both_setters(context: Context) -> None:
    node = Checked(context)
    try:
        (result,) = node.set_parameters([Parameter('gravity', value=1000.0)])
        assert (result.successful, result.reason) == (False, GRAVITY_REFUSAL)
        result = node.set_parameters_atomically(
            [Parameter('gravity', value=9.0), Parameter('model.modes', value=129)]
        )
        assert not result.successful
        assert result.reason.startswith('model.modes must be within [1, 128], got 129')
        (result,) = node.set_parameters([Parameter('model.nonlinearity', value='bogus')])
        assert result.reason.startswith('model.nonlinearity must be one of ')
        assert result.reason.endswith(", got 'bogus'")
        (result,) = node.set_parameters([Parameter('gravity', value='abc')])
        assert result.reason == "gravity must be a number, got 'abc'"
        assert node.get_parameter('gravity').value == 9.81  # nothing refused applied
        assert node.get_parameter('model.modes').value == 4
        assert node.seen == []
    finally:
        node.destroy_node()


def test_a_value_the_schema_accepts_is_converted_and_goes_on_to_rclpy(context: Context) -> None:
    node = Checked(context)
    try:
        (result,) = node.set_parameters([Parameter('gravity', value=10)])  # an integer
        assert result.successful, result.reason
        assert node.get_parameter('gravity').value == 10.0
        assert node.get_parameter('gravity').type_ == Parameter.Type.DOUBLE
        assert [p.name for p in node.seen[-1]] == ['gravity']
        (result,) = node.set_parameters([Parameter('fixed', value=5.0)])  # read-only: rclpy's
        assert not result.successful and 'read-only' in result.reason
        (result,) = node.set_parameters([Parameter('use_sim_time', value=False)])  # rclpy's own
        assert result.successful
    finally:
        node.destroy_node()
