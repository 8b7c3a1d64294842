"""Command lines of the tools: rig parameters spelled as for a ROS node, one-line errors.

`--params-file FILE` (a ROS 2 parameter YAML, e.g. config/paper_rig.yaml) and repeated
`-p NAME:=VALUE` (values parsed as YAML scalars, like `ros2 run ... --ros-args -p`), the later
overriding the earlier, on top of the paper's defaults; every value is checked by its schema in
the core, so a tool refuses it exactly as a node does. This module is the one entry point for
them (`offline`, `paper_figures`, `compare`).

Errors the user made never show a traceback: `OneLineParser` reports a usage error in one line
(`ERROR: ...`, exit 2), and `check_writable` refuses an output that cannot be written before
any work is done.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.files import check_output_file, check_output_folder
from hoist_rig_sim.model.parameters import PARAMETER_NAMES, RigParameters, load_parameter_file
from hoist_rig_sim.usage import OneLineParser

__all__ = [
    'OneLineParser',
    'add_parameter_arguments',
    'check_writable',
    'parameters_from_arguments',
    'parse_assignment',
    'rig_values',
]

# Names of the rig_simulator that make its RigConfig besides the shared ones and drive.* ...
RIG_OPTION_NAMES = (
    'initial_length',
    'initial_amplitude',
    'seed',
    'ideal_exciter.derivative_cutoff',
)
PLANT_GROUPS = ('drive', 'exciter', 'accelerometer')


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
    import yaml  # here: a run without -p (offline's usual one) does not import it

    try:
        value = yaml.safe_load(raw) if raw else ''
    except yaml.YAMLError as err:
        raise ParameterError(
            name, f'{name}: cannot parse value {raw!r}: {_one_line(err)}'
        ) from err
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


def is_rig_name(name: str) -> bool:
    """True for a name that configures the simulated rig (RigConfig)."""
    return (
        name in PARAMETER_NAMES or name in RIG_OPTION_NAMES or name.split('.')[0] in PLANT_GROUPS
    )


def rig_values(params_files: Sequence[str], assignments: Sequence[str]) -> dict[str, object]:
    """The simulator's parameter values of files (rig names only) then -p, checked as a RigConfig.

    Names of other nodes' parameters in a file are ignored (a file may configure the whole
    rig); every -p name must be a rig name.

    Raises:
        ParameterError: a file cannot be read, or a name or value is invalid (named), before
            any work is done.
    """
    from hoist_rig_sim.rig.simulation import RigConfig

    values: dict[str, object] = {}
    for path in params_files:
        values.update((k, v) for k, v in load_parameter_file(path).items() if is_rig_name(k))
    values.update(parse_assignment(text) for text in assignments)
    RigConfig.from_flat(values)
    return values


def check_writable(path: str | Path, *, option: str, folder: bool = False) -> None:
    """Refuse an output that cannot be written, before any work is done.

    The output rule of `hoist_rig_sim.files`: a file may be a regular file (or new), a symlink
    (its target is replaced) or a stream (FIFO, character device, `-`); a folder is created if
    missing. The place is tried (a temporary file created and removed), so that the check holds
    for root and for read-only mounts alike.

    Raises:
        PathError: named `option`; the path is of the wrong kind or cannot be written.
    """
    if folder:
        check_output_folder(path, option=option)
    else:
        check_output_file(path, option=option)


def _one_line(error: BaseException) -> str:
    return ' '.join(str(error).split())
