"""A namespace moves the whole rig: one rig per namespace, side by side on one ROS graph.

Reproductions of issue 16: with `--ros-args -r __ns:=/lab1` on every node the topics stayed
`/hoist/...`, a second rig in `/lab2` was refused as "another rig on this ROS graph", with
`allow_multiple_rigs:=true` the /lab1 controller drove the /lab2 rig, both diagnostics statuses
were named `rig_simulator`, and the real-time `demo` under a namespace failed
(`service /rig_simulator/resume is not available`).
"""

from __future__ import annotations

from pathlib import Path
import re
import subprocess
import time
from typing import Any

import numpy as np
import pytest
from ros_support import GraphProbe, NodeProcess, installed_executable

from hoist_rig_sim import topics
from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.analysis.bag_reader import read_raw
from hoist_rig_sim.analysis.recording import recorded_namespace
from hoist_rig_sim.nodes._graph import START_WINDOW_S

DEMO_TIMEOUT_S = 300.0
# A short travel per rig (the demo's two cycles between 0.8 m and it): different in each lab,
# so that a controller driving the other rig shows in the end lengths.
LAB_TRAVEL_M = {'/lab1': 1.3, '/lab2': 1.6}
RIG_TOPICS = [topics.IMU, topics.JOINT_STATES, topics.ROPE_STATE]
RIG_COMMANDS = [topics.SPEED_COMMAND, topics.EXCITER_COMMAND]
NODES = ('mcap_recorder', 'rig_simulator', 'vfd_controller', 'signal_generator')


def in_lab(namespace: str) -> list[str]:
    return ['-r', f'__ns:={namespace}']


def test_the_topic_names_at_the_root_are_unchanged_and_a_namespace_moves_them() -> None:
    assert [topics.relative(t) for t in RIG_TOPICS] == [
        'hoist/sensor/imu',
        'hoist/drive/joint_states',
        'hoist/rope/state',
    ]
    assert topics.in_namespace(topics.IMU, '/') == '/hoist/sensor/imu'
    assert topics.in_namespace(topics.IMU, '/lab1') == '/lab1/hoist/sensor/imu'
    assert topics.relative(topics.DIAGNOSTICS) == topics.in_namespace(
        topics.DIAGNOSTICS, '/lab1'
    ) == '/diagnostics'  # fmt: skip
    assert topics.in_namespace(topics.CLOCK, '/lab1') == '/clock'


def graph_of(probe: GraphProbe) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Topic -> full names of its publishers, and of its subscribers."""
    publishers: dict[str, set[str]] = {}
    subscribers: dict[str, set[str]] = {}
    for topic, _ in probe.node.get_topic_names_and_types():
        for found, infos in (
            (publishers, probe.node.get_publishers_info_by_topic(topic)),
            (subscribers, probe.node.get_subscriptions_info_by_topic(topic)),
        ):
            found[topic] = {f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos}
    return publishers, subscribers


def test_a_simulator_at_the_root_and_one_in_lab1_share_a_graph_with_their_own_names(
    ros_env: dict[str, str],
) -> None:
    quiet = ['-p', 'rope_state_rate:=10.0']
    with (
        GraphProbe() as probe,
        NodeProcess('rig_simulator', ['--ros-args', *quiet], ros_env) as root,
        NodeProcess('rig_simulator', ['--ros-args', *quiet, *in_lab('/lab1')], ros_env) as lab,
    ):
        statuses: set[str] = set()
        from diagnostic_msgs.msg import DiagnosticArray

        probe.node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda m: statuses.update(s.name for s in m.status),
            10,
        )
        wanted = {'/rig_simulator', '/lab1/rig_simulator'}
        assert probe.spin_until(lambda: wanted <= statuses, 120.0), statuses
        graph: list[tuple[dict[str, set[str]], dict[str, set[str]]]] = []

        def every_endpoint_named() -> bool:  # DDS knows endpoints before their nodes' names
            graph[:] = [graph_of(probe)]
            names = {n for side in graph[0] for found in side.values() for n in found}
            return not any('_NODE_NAME_UNKNOWN_' in name for name in names)

        assert probe.spin_until(every_endpoint_named, 20.0), graph
        publishers, subscribers = graph[0]
        services = {name for name, _ in probe.node.get_service_names_and_types()}
        assert root.process.poll() is None and lab.process.poll() is None
    for topic in RIG_TOPICS:
        assert publishers[topic] == {'/rig_simulator'}, topic
        assert publishers[topics.in_namespace(topic, '/lab1')] == {'/lab1/rig_simulator'}
    for topic in RIG_COMMANDS:
        assert subscribers[topic] == {'/rig_simulator'}
        assert subscribers[topics.in_namespace(topic, '/lab1')] == {'/lab1/rig_simulator'}
    assert {'/rig_simulator/pause', '/lab1/rig_simulator/pause'} <= services
    assert publishers['/diagnostics'] >= wanted


def test_a_second_simulator_in_the_same_namespace_is_refused_naming_it(
    ros_env: dict[str, str],
) -> None:
    args = ['--ros-args', *in_lab('/lab1')]
    with GraphProbe() as probe, NodeProcess('rig_simulator', args, ros_env):
        imu = topics.in_namespace(topics.IMU, '/lab1')
        assert probe.spin_until(lambda: probe.node.get_publishers_info_by_topic(imu), 120.0)
        # past the first rig's own start window: a rival seen inside it would end the first
        # one too (msg_docs/rig_simulator.md, One rig per namespace)
        time.sleep(START_WINDOW_S + 1.0)
        with NodeProcess('rig_simulator', [*args, '-r', '__node:=second'], ros_env) as second:
            code = second.process.wait(timeout=60.0)
            output = second.output()
    assert code == 1, output
    assert 'another rig is in namespace /lab1' in output
    assert f'{imu} is also published by /lab1/rig_simulator' in output


# -- two complete rigs (the demo's four nodes each), side by side in /lab1 and /lab2 ----------


def start_demo(namespace: str, bag: Path, env: dict[str, str], *extra: str) -> Any:
    travel = LAB_TRAVEL_M[namespace]
    command = [
        str(installed_executable('demo')), '--bag', str(bag), *extra,
        '--ros-args', *in_lab(namespace), '-p', f'travel.max_length:={travel}',
    ]  # fmt: skip
    return subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def end_lengths(output: str) -> list[float]:
    return [float(length) for length in re.findall(r'(?:down|up) \d ([\d.]+) m \(', output)]


@pytest.fixture(scope='module')
def two_labs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, Path]]:
    """Two real-time demos at once on one domain, in /lab1 and /lab2: exit code, output, bag."""
    from conftest import acquire_domain_env

    folder = tmp_path_factory.mktemp('labs')
    with acquire_domain_env() as env:
        runs = {ns: start_demo(ns, folder / ns.strip('/'), env) for ns in LAB_TRAVEL_M}
        outputs = {ns: run.communicate(timeout=DEMO_TIMEOUT_S)[0] for ns, run in runs.items()}
    return {ns: (runs[ns].returncode, outputs[ns], folder / ns.strip('/')) for ns in runs}


@pytest.mark.slow
@pytest.mark.parametrize('namespace', sorted(LAB_TRAVEL_M))
def test_two_demo_rigs_side_by_side_each_pass_the_demos_checks(
    two_labs: dict[str, tuple[int, str, Path]], namespace: str
) -> None:
    code, output, _ = two_labs[namespace]
    assert code == 0, output
    assert 'demo: complete' in output
    travel = LAB_TRAVEL_M[namespace]
    assert end_lengths(output) == pytest.approx([travel, 0.8, travel, 0.8], abs=5e-3)


@pytest.mark.slow
@pytest.mark.parametrize('namespace', sorted(LAB_TRAVEL_M))
def test_each_lab_is_recorded_into_its_own_bag_under_its_namespace(
    two_labs: dict[str, tuple[int, str, Path]], namespace: str
) -> None:
    _, output, bag = two_labs[namespace]
    other = next(ns for ns in LAB_TRAVEL_M if ns != namespace)
    names = set(read_raw(bag, topics=set()).counts)
    own = {topics.in_namespace(t, namespace) for t in RIG_TOPICS + RIG_COMMANDS}
    assert own <= names, output
    assert not [name for name in names if name.startswith(('/hoist/', f'{other}/'))]
    recording = read_recording(bag, namespace=namespace)
    # The sheave turns as this lab's plan asks (0 rad at the top; 10 rad in /lab1, 16 rad in
    # /lab2, within the controller's overshoot on the way): its own rig, driven only by its own
    # controller (a second controller doubled the speed: 70-76 rad).
    travel = LAB_TRAVEL_M[namespace] - 0.8
    sheave_radius = 0.05
    assert recording.sheave_angle.max() == pytest.approx(travel / sheave_radius, abs=0.5)
    assert float(np.max(recording.rope['l'])) == pytest.approx(LAB_TRAVEL_M[namespace], abs=0.02)
    # Only this lab's nodes are in its custom_data (its recorder sees both labs' /diagnostics).
    custom = recording.metadata['custom_data']
    assert isinstance(custom, dict)
    nodes = {key.split('.', 1)[1] for key in custom if key.startswith('parameters.')}
    assert nodes == {f'{namespace}/{node}' for node in NODES}
    spacing_ns = np.diff(recording.imu_stamp_ns)
    assert spacing_ns.min() == spacing_ns.max() == 1_000_000
    found = read_recording(bag, namespace=None)  # as `compare` reads it: its IMU's namespace
    assert np.array_equal(found.imu_stamp_ns, recording.imu_stamp_ns)


def test_a_bags_namespace_is_that_of_its_one_imu_topic() -> None:
    def metadata(*names: str) -> dict[str, object]:
        listed = [{'topic_metadata': {'name': name}} for name in names]
        return {'topics_with_message_count': listed}

    assert recorded_namespace(metadata('/diagnostics', '/lab1/hoist/sensor/imu')) == '/lab1'
    assert recorded_namespace(metadata('/a/b/hoist/sensor/imu')) == '/a/b'
    assert recorded_namespace(metadata('/hoist/sensor/imu')) == '/'
    assert recorded_namespace(metadata('/lab1/hoist/sensor/imu', '/hoist/sensor/imu')) == '/'
    assert recorded_namespace({}) == '/'


def test_the_lockstep_demo_runs_in_a_namespace(ros_env: dict[str, str], tmp_path: Path) -> None:
    bag = tmp_path / 'lab1'
    run = start_demo('/lab1', bag, ros_env, '--lockstep')
    output = run.communicate(timeout=DEMO_TIMEOUT_S)[0]
    assert run.returncode == 0, output
    names = set(read_raw(bag, topics=set()).counts)
    assert {topics.in_namespace(t, '/lab1') for t in RIG_TOPICS} <= names
    assert not [name for name in names if name.startswith('/hoist/')]
    assert end_lengths(output) == pytest.approx([1.3, 0.8, 1.3, 0.8], abs=5e-3)
