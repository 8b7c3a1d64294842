"""config/foxglove_layout.json and config/rope.rviz show what the rig publishes; installed."""

from __future__ import annotations

import json
from pathlib import Path
import re

from ament_index_python.packages import get_package_share_directory
import yaml

from hoist_rig_sim import topics
from hoist_rig_sim.nodes._rig_outputs import rope_state_labels
from hoist_rig_sim.rig.rope_view import MARKER_SCHEMAS

REPO = Path(__file__).resolve().parents[1]
MARKERS = '/' + topics.ROPE_MARKERS.lstrip('/')
FRAME = {schema.name: schema for schema in MARKER_SCHEMAS}['markers.frame_id'].default


def layout() -> dict:
    return json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())


def plotted() -> list[str]:
    return [
        path['value']
        for name, config in layout()['configById'].items()
        if name.startswith('Plot!')
        for path in config['paths']
    ]


def test_the_views_are_installed_in_share() -> None:
    share = Path(get_package_share_directory('hoist_rig_sim')) / 'config'
    for name in ('foxglove_layout.json', 'rope.rviz'):
        assert (share / name).read_text() == (REPO / 'config' / name).read_text()


def test_the_foxglove_3d_panel_shows_the_markers_in_their_frame() -> None:
    [panel] = [c for n, c in layout()['configById'].items() if n.startswith('3D!')]
    assert panel['followTf'] == FRAME
    assert panel['topics'][MARKERS]['visible'] is True


def test_the_foxglove_plots_read_the_imu_the_energy_and_the_frequencies() -> None:
    labels = rope_state_labels(4)
    assert f'{topics.IMU}.linear_acceleration.y' in plotted()  # transverse, REP 103 / CONTRACT
    assert f'{topics.ROPE_STATE}.data[{labels.index("energy")}]' in plotted()
    [script] = layout()['userNodes'].values()
    output = re.search(r'export const output = "([^"]+)"', script['sourceCode'])
    assert output is not None
    assert f'{output[1]}.first_natural_frequency_hz' in plotted()
    assert f'{output[1]}.excitation_frequency_hz' in plotted()
    assert f'export const inputs = ["{topics.ROPE_STATE}"]' in script['sourceCode']
    for label in re.findall(r'labels\.indexOf\("(\w+)"\)', script['sourceCode']):
        assert label in labels


def test_the_rviz_config_shows_the_markers_in_its_fixed_frame() -> None:
    config = yaml.safe_load((REPO / 'config' / 'rope.rviz').read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == FRAME
    [display] = [d for d in manager['Displays'] if d['Class'].endswith('/MarkerArray')]
    assert display['Topic']['Value'] == MARKERS
    assert display['Topic']['Durability Policy'] == 'Transient Local'
