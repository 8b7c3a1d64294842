"""A node started from its installed executable joins the graph and stops cleanly on SIGINT."""

from __future__ import annotations

from ros_support import GraphProbe, NodeProcess

NODES = ('signal_generator',)


def test_installed_node_is_seen_by_a_second_process_and_stops_on_sigint(
    ros_env: dict[str, str],
) -> None:
    for name in NODES:
        with NodeProcess(name, [], ros_env) as node, GraphProbe() as probe:
            seen = probe.spin_until(lambda n=name: n in probe.node_names(), timeout_s=20.0)
            assert seen, f'{name} never appeared in the graph: {probe.node_names()}'
            code, seconds = node.interrupt(timeout_s=10.0)
            assert code == 0, node.output()
            assert seconds < 2.0, f'{name} took {seconds:.2f} s to stop'
