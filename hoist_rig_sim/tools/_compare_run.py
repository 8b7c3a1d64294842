"""The work of `compare`: read, re-run or align, compare (see tools/compare.py)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.comparison import Comparison, EnergyCurve, compare_signals
from hoist_rig_sim.analysis.recording import Recording, read_recording
from hoist_rig_sim.analysis.replay import (
    dominant_frequency,
    kinematics,
    natural_frequency_curve,
    replay,
    sample_index,
)
from hoist_rig_sim.recording import RecordingError
from hoist_rig_sim.rig.simulation import RigConfig

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
MOTION_SPEED = 0.01  # m/s of rope: the motion has started once the sheave exceeds it
NATURAL_FREQUENCIES = 3  # f_1 .. f_3 drawn over the spectrogram


@dataclass
class Outcome:
    """What `compare` computed: the comparison, its JSON figures, and where it came from."""

    comparison: Comparison
    figures: dict[str, object]
    notes: list[str] = field(default_factory=list)


def _read(path: Path, allow_truncated: bool) -> Recording:
    # A rig's bag in any namespace (/lab1/hoist/...): the namespace of its IMU topic.
    recording = read_recording(path, allow_truncated=allow_truncated, namespace=None)
    if len(recording.imu_stamp_ns) < 2:
        raise RecordingError(f'bag {path}: fewer than 2 IMU samples on the IMU topic')
    return recording


def bag_parameters(recording: Recording) -> dict[str, object]:
    """The rig_simulator's parameters the bag's custom_data holds (rig names only), or {}.

    `mcap_recorder` and the simulator's own bag store each node's parameters as
    `parameters.<node>`, a YAML mapping (msg_docs/mcap_recorder.md).
    """
    import yaml

    from hoist_rig_sim.tools._arguments import is_rig_name

    custom = recording.metadata.get('custom_data')
    if not isinstance(custom, dict):
        return {}
    for key, text in custom.items():
        if str(key).startswith('parameters.') and str(key).endswith('rig_simulator'):
            try:
                mapping = yaml.safe_load(text) if isinstance(text, str) else text
            except yaml.YAMLError:
                return {}
            if isinstance(mapping, dict):
                return {k: v for k, v in _flat(mapping).items() if is_rig_name(k)}
    return {}


def _flat(mapping: dict[object, object], prefix: str = '') -> dict[str, object]:
    """Nested mappings -> dotted names (a flat mapping stays as it is)."""
    flat: dict[str, object] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def run(options: argparse.Namespace, values: dict[str, object]) -> Outcome:
    """Compare as the parsed options say; raises HoistRigSimError subclasses on bad input.

    The rig is the bag's own (its rig_simulator parameters in custom_data, where recorded),
    with the values of --params-file and -p over it.
    """
    recording = _read(options.bag, options.allow_truncated)
    from_bag = bag_parameters(recording)
    config = RigConfig.from_flat(from_bag | values)
    if options.against_model:
        outcome = _against_model(recording, config, sensor_noise=options.sensor_noise)
        reference = 'model'
    else:
        other = _read(options.against, options.allow_truncated)
        outcome = _against_bag(recording, other, config)
        reference = str(options.against)
    figures = outcome.figures
    figures['mode'] = 'against_model' if options.against_model else 'against_bag'
    figures['bag'] = str(options.bag)
    figures['reference'] = reference
    figures['truncated'] = list(recording.truncated)
    figures['parameters'] = {
        'from_bag': sorted(from_bag),
        'from_arguments': sorted(values),
    }
    figures['notes'] = outcome.notes
    return outcome


def _recorded_energy(recording: Recording, origin_ns: int, label: str) -> list[EnergyCurve]:
    rope = recording.rope
    if 'energy' not in rope or 'stamp' not in rope or not len(rope['energy']):
        return []
    t = rope['stamp'] - origin_ns * 1e-9
    order = np.argsort(t)
    return [EnergyCurve(label, t[order], rope['energy'][order])]


def _against_model(recording: Recording, config: RigConfig, *, sensor_noise: bool) -> Outcome:
    model = replay(recording, config, sensor_noise=sensor_noise)
    index = sample_index(model, recording.imu_stamp_ns)
    matched = index >= 1
    notes = []
    unmatched = int(np.count_nonzero(~matched))
    if unmatched:
        notes.append(f'{unmatched} IMU samples lie off the model grid and are left out')
    index = index[matched]
    result = model.result
    t = result.t[index]
    recorded = recording.transverse_acceleration[matched]
    reference = model.sensor[index, 1]
    excitation = dominant_frequency(model.excitation_command, model.dt)
    energy = _recorded_energy(recording, model.start_ns, 'recorded')
    energy.append(EnergyCurve('model', result.t, result.energy))
    comparison = compare_signals(
        t,
        recorded,
        reference,
        length=result.l[index],
        speed=result.v[index],
        acceleration=result.a[index],
        natural_frequencies=natural_frequency_curve(
            config, result.l[index], modes=NATURAL_FREQUENCIES
        ),
        excitation_frequency=excitation,
        labels=('recorded', 'model'),
        energy=energy,
    )
    figures = comparison.figures()
    figures['model_inputs'] = model.source
    figures['sensor_noise'] = sensor_noise
    if model.source == 'drive_feedback':
        notes.append(
            'no applied inputs in the bag: the model runs on the drive feedback (joint states) '
            'and the exciter commands at their log times'
        )
    return Outcome(comparison, figures, notes)


def motion_start_ns(recording: Recording, config: RigConfig, label: str) -> int:
    """Stamp (ns) where the sheave's rope speed first exceeds MOTION_SPEED (interpolated).

    Raises:
        RecordingError: the recording has no joint states, or the car never moves.
    """
    stamps = recording.joint_stamp_ns
    if len(stamps) < 2:
        raise RecordingError(f'{label}: no joint states: cannot find the start of the motion')
    speed = np.abs(config.drive.sheave_radius * recording.sheave_speed)
    moving = np.flatnonzero(speed > MOTION_SPEED)
    if not len(moving):
        raise RecordingError(
            f'{label}: the car never moves faster than {MOTION_SPEED} m/s: no motion to align on'
        )
    k = int(moving[0])
    if k == 0:
        return int(stamps[0])
    share = (MOTION_SPEED - speed[k - 1]) / (speed[k] - speed[k - 1])
    return int(stamps[k - 1]) + round(share * int(stamps[k] - stamps[k - 1]))


def _against_bag(recording: Recording, other: Recording, config: RigConfig) -> Outcome:
    start = motion_start_ns(recording, config, 'BAG')
    other_start = motion_start_ns(other, config, 'BAG2')
    offset = other_start - start  # BAG2 stamp = BAG stamp + offset
    stamps = recording.imu_stamp_ns
    other_stamps = other.imu_stamp_ns
    period = int(np.median(np.diff(stamps)))
    snapped = round(offset / period) * period
    notes = []
    if abs(offset - snapped) <= 0.01 * period:  # whole samples apart: compare sample for sample
        offset = snapped
        position = np.searchsorted(other_stamps, stamps + offset)
        position = np.minimum(position, len(other_stamps) - 1)
        matched = other_stamps[position] == stamps + offset
        reference = other.transverse_acceleration[position[matched]]
    else:
        shifted = (stamps + offset - other_stamps[0]) * 1e-9
        other_t = (other_stamps - other_stamps[0]) * 1e-9
        matched = (shifted >= other_t[0]) & (shifted <= other_t[-1])
        reference = np.interp(shifted[matched], other_t, other.transverse_acceleration)
        notes.append('BAG2 is interpolated linearly between its samples (not whole samples apart)')
    if np.count_nonzero(matched) < 2:
        raise RecordingError('BAG and BAG2 do not overlap once aligned by the motion start')
    origin = int(stamps[0])
    t = (stamps[matched] - origin) * 1e-9
    motion = kinematics(recording, config, origin, t)
    commands = recording.exciter_command
    excitation = None
    if len(commands):
        grid = np.arange(int(commands.stamp_ns[0]), int(commands.stamp_ns[-1]) + 1, period)
        held = commands.values[np.searchsorted(commands.stamp_ns, grid, side='right') - 1]
        excitation = dominant_frequency(held, period * 1e-9)
    energy = _recorded_energy(recording, origin, 'BAG')
    energy += _recorded_energy(other, origin + offset, 'BAG2')
    comparison = compare_signals(
        t,
        recording.transverse_acceleration[matched],
        reference,
        length=motion[:, 0],
        speed=motion[:, 1],
        acceleration=motion[:, 2],
        natural_frequencies=natural_frequency_curve(
            config, motion[:, 0], modes=NATURAL_FREQUENCIES
        ),
        excitation_frequency=excitation,
        labels=('BAG', 'BAG2'),
        energy=energy,
    )
    figures = comparison.figures()
    left_out = int(np.count_nonzero(~matched))
    if left_out:
        notes.append(f'{left_out} samples of BAG have no counterpart in BAG2 and are left out')
    figures['alignment'] = {
        'motion_start_bag_s': (start - origin) * 1e-9,
        'motion_start_bag2_s': (other_start - int(other_stamps[0])) * 1e-9,
        'offset_s': offset * 1e-9,
        'whole_samples': not notes or 'interpolated' not in notes[0],
    }
    return Outcome(comparison, figures, notes)
