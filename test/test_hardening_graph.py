"""One rig per namespace, and the wrong message type on a command topic is reported.

Reproductions of issue 10 through the installed executables: two `rig_simulator` processes on
one domain both published (the IMU stream interleaved); a `std_msgs/Int32` publisher on
/hoist/motor/speed_command was simply not matched, nothing said so.
"""

from __future__ import annotations

import time

from ros_support import GraphProbe, NodeProcess

from hoist_rig_sim import topics


def wait_until_joined(name: str, timeout_s: float = 30.0) -> bool:
    with GraphProbe() as probe:
        return bool(probe.spin_until(lambda: name in probe.node_names(), timeout_s))


def test_a_second_rig_exits_1_naming_the_first(ros_env: dict[str, str]) -> None:
    from hoist_rig_sim.nodes._graph import START_WINDOW_S

    with NodeProcess('rig_simulator', [], ros_env) as first:
        started = time.monotonic()
        assert wait_until_joined('rig_simulator')
        # past the first rig's own start window: a rival seen inside it would end the first
        # one instead (msg_docs/rig_simulator.md, One rig per namespace)
        time.sleep(max(0.0, started + START_WINDOW_S + 1.0 - time.monotonic()))
        with NodeProcess(
            'rig_simulator', ['--ros-args', '-r', '__node:=rig_b'], ros_env
        ) as second:
            code = second.process.wait(timeout=30.0)
            output = second.output()
        assert code == 1, output
        (line,) = [line for line in output.splitlines() if line.startswith('ERROR')]
        assert line.startswith('ERROR: another rig is in namespace / of this ROS graph')
        assert f'{topics.IMU} is also published by /rig_simulator' in line
        assert 'allow_multiple_rigs:=true' in line
        assert first.process.poll() is None  # the first one goes on
        code, _ = first.interrupt(timeout_s=10.0)
    assert code == 0


def test_allow_multiple_rigs_lets_two_run(ros_env: dict[str, str]) -> None:
    allow = ['--ros-args', '-p', 'allow_multiple_rigs:=true']
    with (
        NodeProcess('rig_simulator', allow, ros_env) as first,
        NodeProcess('rig_simulator', [*allow, '-r', '__node:=rig_b'], ros_env) as second,
    ):
        assert wait_until_joined('rig_simulator') and wait_until_joined('rig_b')
        with GraphProbe() as probe:
            probe.spin_until(lambda: False, 6.0)  # long past discovery: neither ends the other
        assert first.process.poll() is None and second.process.poll() is None
        assert first.interrupt(timeout_s=10.0)[0] == 0
        assert second.interrupt(timeout_s=10.0)[0] == 0


def test_a_publisher_of_the_wrong_type_on_a_command_topic_is_an_error_in_diagnostics(
    ros_env: dict[str, str],
) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from std_msgs.msg import Int32

    with NodeProcess('rig_simulator', [], ros_env) as rig, GraphProbe('int_talker') as probe:
        statuses: list[DiagnosticStatus] = []
        probe.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, lambda m: statuses.extend(m.status), 10
        )
        wrong = probe.node.create_publisher(Int32, topics.SPEED_COMMAND, 10)
        wrong.publish(Int32(data=100))

        def reported() -> DiagnosticStatus | None:
            return next((s for s in statuses if 'int_talker' in s.message), None)

        status = probe.spin_until(reported, timeout_s=30.0)
        assert status is not None, rig.output() if rig.process.poll() is not None else statuses
        assert status.level == DiagnosticStatus.ERROR
        assert (
            f'/int_talker publishes std_msgs/msg/Int32 on {topics.SPEED_COMMAND}, which takes '
            'std_msgs/msg/Float64' in status.message
        )
        values = {kv.key: kv.value for kv in status.values}
        assert 'int_talker' in values['graph_problems']
        code, _ = rig.interrupt(timeout_s=10.0)
        output = rig.output()
    assert code == 0
    assert output.count('/int_talker publishes std_msgs/msg/Int32') == 1  # logged once
