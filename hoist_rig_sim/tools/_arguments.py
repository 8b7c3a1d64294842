"""Rig parameters on the command line of the offline tools, spelled as for a ROS node.

`--params-file FILE` (a ROS 2 parameter YAML, e.g. config/paper_rig.yaml) and repeated
`-p NAME:=VALUE` (values parsed as YAML scalars, like `ros2 run ... --ros-args -p`), the later
overriding the earlier, on top of the paper's defaults.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import yaml

from hoist_rig_sim.model.errors import ParameterError
from hoist_rig_sim.model.parameters import RigParameters, load_parameter_file


def add_parameter_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --params-file and -p NAME:=VALUE to `parser`."""
    parser.add_argument(
        '--params-file',
        metavar='FILE',
        action='append',
        default=[],
        help='ROS 2 parameter YAML file with rig parameters (repeatable)',
    )
    parser.add_argument(
        '-p',
        '--param',
        metavar='NAME:=VALUE',
        action='append',
        default=[],
        help='set one rig parameter, e.g. -p model.modes:=8 (repeatable)',
    )


def parse_assignment(text: str) -> tuple[str, object]:
    """Split `NAME:=VALUE`; the value is read as a YAML scalar (8 -> int, 1.0e+11 -> float)."""
    name, separator, raw = text.partition(':=')
    if not separator or not name:
        raise ParameterError('-p', f'-p expects NAME:=VALUE, got {text!r}')
    try:
        value = yaml.safe_load(raw) if raw else ''
    except yaml.YAMLError as err:
        raise ParameterError(name, f'{name}: cannot parse value {raw!r}: {err}') from err
    return name, value


def parameters_from_arguments(
    params_files: Sequence[str], assignments: Sequence[str]
) -> RigParameters:
    """Validated RigParameters from parameter files then -p assignments.

    Raises:
        ParameterError: a file cannot be read, or a name or value is invalid (named).
    """
    values: dict[str, object] = {}
    for path in params_files:
        values.update(load_parameter_file(path))
    values.update(parse_assignment(text) for text in assignments)
    return RigParameters.from_flat(values)
