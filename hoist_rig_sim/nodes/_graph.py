"""The ROS graph around a node: one rig per namespace, and the right message types on its inputs.

Two simulators in one namespace of one domain both publish (their IMU streams interleave), and a
publisher of the wrong type on a command topic is simply not matched by DDS: neither is an error
anywhere else. Rigs in other namespaces (`--ros-args -r __ns:=/lab2`) have topics of their own
and are no rivals. `GraphGuard` looks for both in the graph cache (no message is
exchanged): `refuse_rivals` once at start, `problems` at the diagnostics rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from hoist_rig_sim import topics
from hoist_rig_sim.errors import HoistRigSimError

#: How long after its creation a starting node waits for discovery before it goes on (s).
DISCOVERY_WAIT_S = 0.5
#: After that, for this long (s) a rival still ends the starting node (discovery may be slow).
START_WINDOW_S = 5.0
#: How long a rival's node name is waited for once its publishers are seen (s).
NAME_WAIT_S = 5.0  # a rival's endpoints seen, its node's name not yet: 1 s was short under load
_POLL_S = 0.05
_UNKNOWN = '_NODE_NAME_UNKNOWN_'
_WATCH_PERIOD_S = 0.1


RIG_OUTPUTS = (topics.IMU, topics.JOINT_STATES, topics.ROPE_STATE)
RIG_INPUTS = (topics.SPEED_COMMAND, topics.EXCITER_COMMAND)


class GraphError(HoistRigSimError):
    """Another rig is on the graph (the message names it)."""


@dataclass
class GraphGuard:
    """Graph checks of one node.

    Attributes:
        node: the node whose graph is watched.
        outputs: topic -> message type (e.g. 'sensor_msgs/msg/Imu') this node alone publishes;
            a relative name is resolved in the node's namespace.
        inputs: topic -> message type this node subscribes (commands).
        reported: problems already logged (each is logged once, while it lasts).
    """

    node: Node
    outputs: Mapping[str, str]
    inputs: Mapping[str, str]
    reported: set[str] = field(default_factory=set)
    created: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        resolve = self.node.resolve_topic_name  # remapped, fully qualified names
        self.outputs = {resolve(topic): kind for topic, kind in self.outputs.items()}
        self.inputs = {resolve(topic): kind for topic, kind in self.inputs.items()}

    def rivals(self) -> list[str]:
        """Another node of this node's name, or other publishers on its outputs, as sentences."""
        found = []
        me = (self.node.get_name(), self.node.get_namespace())
        twins = self.node.get_node_names_and_namespaces().count(me)
        if twins > 1:
            found.append(f'another node named {_full_name(*me)} is running')
        for topic in self.outputs:
            others = [
                _full_name(info.node_name, info.node_namespace)
                for info in self.node.get_publishers_info_by_topic(topic)
            ]
            if _full_name(*me) in others:
                others.remove(_full_name(*me))  # this node's own publisher
            if others:
                found.append(f'{topic} is also published by {", ".join(sorted(set(others)))}')
        return found

    def refuse_rivals(self, *, wait_s: float = DISCOVERY_WAIT_S) -> None:
        """Raise GraphError if another rig is seen before `wait_s` after this guard's creation.

        Raises:
            GraphError: naming the other node and the topics it publishes.
        """
        deadline = self.created + wait_s
        while True:
            self._raise_on_rivals()
            if time.monotonic() >= deadline:
                return
            time.sleep(_POLL_S)

    def watch_start(self, *, window_s: float = START_WINDOW_S) -> None:
        """Go on looking for a rival while the node runs its first `window_s` seconds.

        A rival found then raises GraphError from a timer callback: the executor passes it to
        `spin_node`, which prints it and exits 1.
        """
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        end = time.monotonic() + window_s

        def check() -> None:
            if time.monotonic() >= end:
                timer.cancel()
                return
            self._raise_on_rivals()

        timer = self.node.create_timer(_WATCH_PERIOD_S, check, clock=steady)

    def _raise_on_rivals(self) -> None:
        found = self.rivals()
        deadline = time.monotonic() + NAME_WAIT_S
        while found and _UNKNOWN in ' '.join(found) and time.monotonic() < deadline:
            time.sleep(_POLL_S)  # its endpoints are known, its node name not yet: wait for it
            found = self.rivals() or found
        if found:
            namespace = self.node.get_namespace()
            raise GraphError(
                f'another rig is in namespace {namespace} of this ROS graph (domain and '
                f'discovery range): {_readable("; ".join(found))}. Stop it, start this one in '
                'another namespace (--ros-args -r __ns:=/NAME), use another ROS_DOMAIN_ID, or '
                'set allow_multiple_rigs:=true'
            )

    def wrong_types(self) -> list[str]:
        """Publishers of another message type on the input topics, as sentences."""
        found = []
        for topic, expected in self.inputs.items():
            for info in self.node.get_publishers_info_by_topic(topic):
                if info.topic_type != expected:
                    found.append(
                        f'{_full_name(info.node_name, info.node_namespace)} publishes '
                        f'{info.topic_type} on {topic}, which takes {expected}: its messages '
                        'never arrive'
                    )
        return found

    def problems(self, *, rivals: bool = True) -> list[str]:
        """Everything wrong now (wrong types; other rigs unless `rivals` is False).

        A problem seen for the first time is logged as an error; it is logged again only after
        it went away and came back.
        """
        current = [_readable(p) for p in self.wrong_types() + (self.rivals() if rivals else [])]
        for problem in current:
            if problem not in self.reported:
                self.node.get_logger().error(problem)
        self.reported = set(current)
        return current


def _full_name(name: str, namespace: str) -> str:
    return f'{namespace.rstrip("/")}/{name}'


def _readable(problem: str) -> str:
    return problem.replace(f'_NODE_NAMESPACE_UNKNOWN_/{_UNKNOWN}', 'a node not yet named')


def rig_guard(node: Node) -> GraphGuard:
    """The graph checks of the rig simulator: its sensor outputs and its command inputs."""
    return GraphGuard(
        node,
        outputs={topics.relative(topic): topics.MESSAGE_TYPES[topic] for topic in RIG_OUTPUTS},
        inputs={topics.relative(topic): topics.MESSAGE_TYPES[topic] for topic in RIG_INPUTS},
    )
