"""A test's view of a running rig (ROS): its rope state and diagnostics, its services.

`RigObserver` is the test kit's own node on the rig's domain and in its namespace, spun on demand
by the test's thread (`hoist_rig_sim.testing.Rig`); `RigState` is the rig as its last rope state
reported it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import topics
from hoist_rig_sim.errors import RigError

__all__ = ['FAULT_NAMES', 'RigObserver', 'RigState']

SIMULATOR = 'rig_simulator'
FAULT_PREFIX = 'FAULT: '  # the simulator's diagnostics message while a fault is latched
# The rope state's `fault` entry (msg_docs/rig_simulator.md) by code.
FAULT_NAMES = {1: 'upper limit switch', 2: 'lower limit switch', 3: 'rope model diverged'}
HISTORY = 100_000  # rope states the kit keeps for a failing test's plot (33 min at 50 Hz)
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RigState:
    """The rig as its last rope state reported it (50 Hz of rig time, and at once on a fault).

    Attributes:
        time: rig time since the simulator started (s); resets do not restart it.
        length: rope length (m).
        speed: rope speed (m/s), + lowering.
        fault: the latched fault ('upper limit switch', 'lower limit switch', 'rope model
            diverged') or None.
        fault_time: rig time (s) of the sample at which that fault latched, or None.
        values: every entry of the rope state by label (msg_docs/rig_simulator.md).
    """

    time: float
    length: float
    speed: float
    fault: str | None
    values: Mapping[str, float] = field(default_factory=dict)
    fault_time: float | None = None


class RigObserver:
    """The test's own view of the rig: rope state and diagnostics, services; spun on demand."""

    def __init__(self, domain_id: int, namespace: str = '/') -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        # In the rig's namespace: relative topic and service names are the rig's.
        self.node = rclpy.create_node('rig_test_kit', context=self.context, namespace=namespace)
        self.namespace = self.node.get_namespace()
        self._simulator = f'{self.namespace.rstrip("/")}/{SIMULATOR}'  # its diagnostics name
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.diagnostics_fault: str | None = None
        self._rope: dict[str, float] | None = None
        self._origin: float | None = None
        self._history: deque[tuple[float, float, float, float, float]] = deque(maxlen=HISTORY)
        self._closed = False
        # Best effort: the kit never holds a reliable writer back (nor a lockstep period).
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray

        rope_state = topics.relative(topics.ROPE_STATE)
        self.node.create_subscription(Float64MultiArray, rope_state, self._on_rope, qos)
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 10
        )

    def _on_rope(self, message: Any) -> None:
        labels = message.layout.dim[0].label.split(',')
        values = dict(zip(labels, message.data, strict=False))
        if self._origin is None:
            self._origin = values['stamp'] - values['t']
        self._rope = values
        self._history.append(
            (
                values['stamp'] - self._origin,
                values['accel_sensor'],
                values['l'],
                values['motor_setpoint'],
                values['exciter_command'],
            )
        )

    def _on_diagnostics(self, message: Any) -> None:
        for status in message.status:
            if status.name.split(':')[0].strip() != self._simulator:
                continue
            # 'FAULT: lower limit switch, call ~/reset' (latched limit switch or divergence).
            text = str(status.message)
            if text.startswith(FAULT_PREFIX):
                self.diagnostics_fault = text[len(FAULT_PREFIX) :].split(', call ')[0]
            elif text.startswith('stepping stopped'):
                self.diagnostics_fault = text
            else:
                self.diagnostics_fault = None

    def current_fault(self) -> str | None:
        """The rope state's fault; the diagnostics' before the first one or if stepping died."""
        state = self.state()
        if state is None or 'fault' not in state.values:
            return self.diagnostics_fault
        if state.fault is not None:
            return state.fault
        # a divergence in the first sample of a block, or a stepping thread that died, has no
        # rope state of its own; a limit switch always has one (so no stale one after a reset)
        diagnosed = self.diagnostics_fault
        return None if diagnosed is None or 'limit switch' in diagnosed else diagnosed

    def state(self) -> RigState | None:
        """The rig as the last rope state reported it, or None before the first."""
        if self._rope is None or self._origin is None:
            return None
        rope = self._rope
        code = int(rope.get('fault', 0.0))
        fault = FAULT_NAMES.get(code, f'fault code {code}') if code else None
        return RigState(
            time=rope['stamp'] - self._origin,
            length=rope['l'],
            speed=rope['v'],
            fault=fault if 'fault' in rope else self.diagnostics_fault,
            values=dict(rope),
            fault_time=rope['fault_stamp'] - self._origin if fault else None,
        )

    def history(self) -> dict[str, FloatArray]:
        """The rope states received: 'time' (s of rig time) and four entries, as arrays."""
        columns = np.array(self._history, dtype=np.float64).reshape(-1, 5).T
        names = ('time', 'accel_sensor', 'l', 'motor_setpoint', 'exciter_command')
        return dict(zip(names, columns, strict=True))

    def spin_once(self, timeout_s: float) -> None:
        """Take what arrived (rope states, diagnostics), waiting up to timeout_s (s)."""
        if not self._closed:
            self.executor.spin_once(timeout_sec=timeout_s)

    def node_names(self) -> list[tuple[str, str]]:
        """(name, namespace) of every node on the rig's domain."""
        return list(self.node.get_node_names_and_namespaces())

    def trigger(self, service: str, timeout_s: float = 10.0) -> str:
        """Call a std_srvs/Trigger service; its message (RigError when refused or silent)."""
        from std_srvs.srv import Trigger

        client: Any = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise RigError(f'service {service} is not available')
            future = client.call_async(Trigger.Request())
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                raise RigError(f'{service} did not answer within {timeout_s:g} s')
            if not response.success:
                raise RigError(f'{service} refused: {response.message}')
            return str(response.message)
        finally:
            self.node.destroy_client(client)

    def set_parameter(self, node: str, name: str, value: object, timeout_s: float = 10.0) -> None:
        """Set one parameter of another node (RigError with its reason when refused)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client: Any = self.node.create_client(SetParameters, f'{node}/set_parameters')
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise RigError(f'{node} offers no set_parameters service')
            request = SetParameters.Request()
            request.parameters = [Parameter(name, value=value).to_parameter_msg()]  # type: ignore[call-overload, unused-ignore]
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                raise RigError(f'{node} did not answer within {timeout_s:g} s')
            refused = [result.reason for result in response.results if not result.successful]
            if refused:
                raise RigError(f'{node} refused {name} = {value!r}: {refused[0]}')
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Destroy the node and its context (once)."""
        if self._closed:
            return
        self._closed = True
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
