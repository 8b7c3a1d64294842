"""Every node started from its installed executable joins the graph and stops cleanly on SIGINT."""

from __future__ import annotations

from pathlib import Path

import pytest
from ros_support import GraphProbe, NodeProcess

NODES = ('signal_generator', 'vfd_controller', 'rig_simulator', 'mcap_recorder')


@pytest.mark.parametrize('name', NODES)
def test_installed_node_is_seen_by_a_second_process_and_stops_on_sigint(
    name: str, ros_env: dict[str, str], tmp_path: Path
) -> None:
    args = ['--ros-args', '-p', f'bag_path:={tmp_path / "bag"}'] if name == 'mcap_recorder' else []
    with NodeProcess(name, args, ros_env) as node, GraphProbe() as probe:
        seen = probe.spin_until(lambda: name in probe.node_names(), timeout_s=20.0)
        assert seen, f'{name} never appeared in the graph: {probe.node_names()}'
        code, seconds = node.interrupt(timeout_s=10.0)
        assert code == 0, node.output()
        assert seconds < 2.0, f'{name} took {seconds:.2f} s to stop'
