"""Local-only by default, really: a running node's sockets, read from /proc.

Issue 10: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST no DDS frame reached the network, but
every node still bound its DDS ports (discovery and user traffic) on 0.0.0.0, reachable from
the network. env.sh selects config/dds_local_only.xml (shared memory, UDP on the loopback
interface, unicast discovery to 127.0.0.1): every DDS port is then bound to 127.0.0.1. What
remains (docs/security.md): with LOCALHOST the rmw adds a UDP transport of its own for its
localhost discovery, whose two send sockets have ephemeral ports, one on 0.0.0.0 and one on the
host's address; DDS locators (the ports peers are told to send to) never use them. With
ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT the profile alone rules: every socket on loopback.
"""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path
import socket
import struct

import pytest
from ros_support import GraphProbe, NodeProcess

# The RTPS well-known ports of a domain (DDSI-RTPS 9.6.1.1: PB 7400, DG 250, PG 2, d0..d3).
PORT_BASE, DOMAIN_GAIN, PARTICIPANT_GAIN = 7400, 250, 2
PROFILE = Path(os.environ.get('HOIST_DDS_PROFILE', ''))


def bound_sockets(
    pid: int,
) -> list[tuple[str, ipaddress.IPv4Address | ipaddress.IPv6Address, int]]:
    """(protocol, local address, local port) of every inet socket the process holds."""
    inodes = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            target = os.readlink(f'/proc/{pid}/fd/{fd}')
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(target[len('socket:[') : -1])
    found = []
    for protocol in ('udp', 'udp6', 'tcp', 'tcp6'):
        rows = Path(f'/proc/{pid}/net/{protocol}').read_text().splitlines()[1:]
        for row in rows:
            fields = row.split()
            if fields[9] not in inodes:
                continue
            address_hex, port_hex = fields[1].split(':')
            raw = bytes.fromhex(address_hex)
            if len(raw) == 4:
                address = ipaddress.ip_address(
                    socket.inet_ntoa(struct.pack('<I', int(address_hex, 16)))
                )
            else:  # four host-order 32-bit words
                words = struct.unpack('<4I', raw)
                address = ipaddress.ip_address(struct.pack('>4I', *words))
            found.append((protocol, address, int(port_hex, 16)))
    return found


def well_known_ports(domain_id: int, participants: int = 10) -> set[int]:
    base = PORT_BASE + DOMAIN_GAIN * domain_id
    ports = {base, base + 1}  # multicast discovery and user traffic (d0, d2)
    for participant in range(participants):
        ports |= {
            base + 10 + PARTICIPANT_GAIN * participant,
            base + 11 + PARTICIPANT_GAIN * participant,
        }
    return ports


def sockets_of_a_running_node(env: dict[str, str], name: str = 'signal_generator') -> list:
    with NodeProcess(name, [], env) as node:
        with GraphProbe() as probe:
            assert probe.spin_until(lambda: name in probe.node_names(), 20.0)
        sockets = bound_sockets(node.process.pid)
        code, _ = node.interrupt(timeout_s=10.0)
    assert code == 0
    assert sockets, 'the node holds no inet socket: the test would prove nothing'
    return sockets


@pytest.fixture
def local_env(ros_env: dict[str, str]) -> dict[str, str]:
    if not PROFILE.is_file():
        pytest.skip('env.sh selected no DDS profile (the user set ROS_AUTOMATIC_DISCOVERY_RANGE '
                    'or a profile of their own)')  # fmt: skip
    assert ros_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    return ros_env


def test_env_sh_selects_the_installed_profile_for_this_distro(local_env: dict[str, str]) -> None:
    variable = 'FASTRTPS' if local_env.get('ROS_DISTRO') == 'jazzy' else 'FASTDDS'
    assert local_env[f'{variable}_DEFAULT_PROFILES_FILE'] == str(PROFILE)
    assert PROFILE.parts[-3:] == ('hoist_rig_sim', 'config', 'dds_local_only.xml')


def test_every_dds_port_of_a_node_is_bound_to_loopback(local_env: dict[str, str]) -> None:
    sockets = sockets_of_a_running_node(local_env)
    dds_ports = well_known_ports(int(local_env['ROS_DOMAIN_ID']))
    on_dds_ports = [(address, port) for _, address, port in sockets if port in dds_ports]
    assert on_dds_ports, sockets
    assert all(address.is_loopback for address, _ in on_dds_ports), sockets
    # What remains off loopback: the rmw's own send sockets for LOCALHOST discovery, ephemeral
    # ports, at most one on the wildcard and one per other address of this host.
    others = [(address, port) for _, address, port in sockets if not address.is_loopback]
    assert all(port not in dds_ports and port >= 32768 for _, port in others), others
    assert len([a for a, _ in others if a.is_unspecified]) <= 1, others
    assert len(others) <= 2, others


@pytest.mark.parametrize('node', ['signal_generator', 'rig_simulator'])
def test_with_the_profile_alone_every_socket_is_on_loopback(
    local_env: dict[str, str], node: str
) -> None:
    env = dict(local_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SYSTEM_DEFAULT')
    sockets = sockets_of_a_running_node(env, node)
    assert all(address.is_loopback for _, address, _ in sockets), sockets
