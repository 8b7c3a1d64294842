"""`reference_bags`: the paper's four scenarios run on the emulated rig, written as bags.

No ROS graph: `RigSimulation` (the simulator's core, same parameters and noise seed) is stepped
sample by sample with the package's own controller (`control.motion_plan`: plan +
`SpeedCommander` with joint-state feedback at `command_rate`, as `vfd_controller` does) and an
ideal signal generator e(t) = A sin(2 pi F t) at `accelerometer.rate`. Every message is
serialised to CDR by rosbags with the message types the nodes publish and written with
`recording.BagWriter`, topic by topic as the simulator with `record.bag_path` writes them: IMU
at every sample, joint states, rope state, both commands (log time = the time they were
issued) and the applied inputs (`topics.APPLIED_INPUTS`).

Scenarios (the paper's Figs. 6, 7, 9, 10): free down / free up (initial first-mode shape of
amplitude A0, no excitation) and forced down / forced up (from rest, excitation at the first
natural frequency of the mid-travel length: the resonance passage half-way).

    python -m hoist_rig_sim.tools.reference_bags --out-dir bags
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
import math
from pathlib import Path
import sys
from typing import Any, cast

import numpy as np

from hoist_rig_sim import topics
from hoist_rig_sim.control.controller import CONTROLLER_SCHEMAS
from hoist_rig_sim.control.motion_plan import CyclePlan, PlanSegment, Rest, SpeedCommander
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.profiles import TrapezoidalProfile
from hoist_rig_sim.recording import BagWriter
from hoist_rig_sim.rig.simulation import RigConfig, RigSimulation

SCENARIOS = ('free_down', 'free_up', 'forced_down', 'forced_up')
FREE_AMPLITUDE = 2e-3  # m, A0 of the free runs' initial shape
FORCED_AMPLITUDE = 5e-4  # m, the paper's excitation amplitude
CONTROLLER = {schema.name: schema for schema in CONTROLLER_SCHEMAS}
REST_BEFORE_S = 0.5
REST_AFTER_S = 0.5
COMMAND_RATE = cast(float, CONTROLLER['command_rate'].default)  # Hz, vfd_controller's
JOINT_STATES_EVERY = 10  # samples, rig_simulator's joint_states_rate 100 Hz at 1 kHz
ROPE_STATE_EVERY = 20  # samples, rope_state_rate 50 Hz
FRAME_ID = cast(str, topics.IMU_FRAME_ID.default)  # rig_simulator's defaults
SIMULATOR_NODE = '/rig_simulator'  # the parameters are the simulator's (custom_data key)
JOINT_NAME = cast(str, topics.JOINT_NAME.default)
NS_PER_S = 1_000_000_000
# Stamps as on a real rig's clock (2025-12-15T12:00:00Z), not at the epoch.
START_NS = 1_765_800_000 * NS_PER_S
ROPE_STATE_HEAD = topics.ROPE_STATE_HEAD


@dataclass(frozen=True)
class Scenario:
    """One reference run: direction, initial amplitude A0 (m), excitation amplitude (m)."""

    name: str
    direction: str
    initial_amplitude: float
    excitation_amplitude: float


def scenario(name: str) -> Scenario:
    """The scenario called `name` (one of SCENARIOS)."""
    kind, direction = name.split('_')
    if kind == 'free':
        return Scenario(name, direction, FREE_AMPLITUDE, 0.0)
    return Scenario(name, direction, 0.0, FORCED_AMPLITUDE)


def rope_state_labels(modes: int) -> tuple[str, ...]:
    """The rope state's labels as rig_simulator lays them out (msg_docs/rig_simulator.md)."""
    index = range(1, modes + 1)
    return (
        *ROPE_STATE_HEAD,
        *(f'q_{i}' for i in index),
        *(f'q_dot_{i}' for i in index),
        *(f'f_{i}' for i in index),
    )


class _Messages:
    """rosbags message classes and the CDR serialiser (ROS-free)."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.types = self.store.types

    def serialize(self, message: Any, msgtype: str) -> bytes:
        return bytes(self.store.serialize_cdr(message, msgtype))

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        return self.types['std_msgs/msg/Header'](
            stamp=self.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=frame_id,
        )

    def multiarray(self, labels: Sequence[str], values: Sequence[float]) -> Any:
        dimension = self.types['std_msgs/msg/MultiArrayDimension'](
            label=','.join(labels), size=len(labels), stride=len(labels)
        )
        layout = self.types['std_msgs/msg/MultiArrayLayout'](dim=[dimension], data_offset=0)
        return self.types['std_msgs/msg/Float64MultiArray'](
            layout=layout, data=np.array(values, dtype=np.float64)
        )


def write_scenario(
    spec: Scenario, path: Path, *, config: RigConfig | None = None, applied: bool = True
) -> int:
    """Run one scenario on the rig and write it as the bag `path`; returns the IMU samples.

    Args:
        spec: the scenario.
        path: bag folder to create (must not exist).
        config: the rig (default: the paper's rig, seed 0); its initial length and amplitude
            are set from the scenario.
        applied: also write the applied inputs (as the simulator's own bag has them).
    """
    base = config if config is not None else RigConfig()
    travel = base.rig.travel
    top, bottom = travel.min_length, travel.max_length
    start, end = (top, bottom) if spec.direction == 'down' else (bottom, top)
    rig_config = RigConfig(
        rig=base.rig,
        drive=base.drive,
        exciter=base.exciter,
        accelerometer=base.accelerometer,
        initial_length=start,
        initial_amplitude=spec.initial_amplitude,
        seed=base.seed,
        derivative_cutoff=base.derivative_cutoff,
    )
    rig = RigSimulation(rig_config)
    run = TrapezoidalProfile(start, end, travel.max_speed, travel.max_acceleration)
    plan = CyclePlan(
        [
            PlanSegment('wait', 0.0, Rest(start, REST_BEFORE_S)),
            PlanSegment('run', REST_BEFORE_S, run),
            PlanSegment('rest', REST_BEFORE_S + run.duration, Rest(end, REST_AFTER_S)),
        ]
    )
    drive = rig_config.drive
    commander = SpeedCommander(
        sheave_radius=drive.sheave_radius,
        gear_ratio=drive.gear_ratio,
        lag_compensation=drive.motor_time_constant,
    )
    frequency = float(RopeModel(base.rig).natural_frequencies(0.5 * (top + bottom))[0])
    dt = rig.sample_period
    count = round(plan.duration / dt)
    command_every = max(1, round(1.0 / (COMMAND_RATE * dt)))
    labels = rope_state_labels(base.rig.model.modes)
    messages = _Messages()
    types = messages.types
    covariance = np.array(rig.linear_acceleration_covariance, dtype=np.float64)
    unknown = np.zeros(9)
    unknown[0] = -1.0
    measured_length: float | None = None
    setpoint = 0.0
    command_ns = 0
    parameters: dict[str, object] = {
        **rig_config.rig.to_flat(),
        **rig_config.drive.to_flat(),
        **rig_config.exciter.to_flat(),
        **rig_config.accelerometer.to_flat(),
        'initial_length': start,
        'initial_amplitude': spec.initial_amplitude,
        'seed': -1 if rig_config.seed is None else rig_config.seed,
        'ideal_exciter.derivative_cutoff': rig_config.derivative_cutoff,
    }
    context = {
        f'parameters.{SIMULATOR_NODE}': parameters,
        'scenario': f'reference_bags {spec.name}: excitation {spec.excitation_amplitude!r} m at '
        f'{frequency!r} Hz, initial amplitude {spec.initial_amplitude!r} m',
    }
    with BagWriter(path, custom_data=context, ros_distro='') as bag:
        for topic in (
            topics.IMU,
            topics.JOINT_STATES,
            topics.ROPE_STATE,
            topics.SPEED_COMMAND,
            topics.EXCITER_COMMAND,
            *((topics.APPLIED_INPUTS,) if applied else ()),
        ):
            bag.add_topic(topic, topics.MESSAGE_TYPES[topic])
        for k in range(count):
            now_ns = START_NS + round(k * dt * NS_PER_S)
            if k % command_every == 0:
                setpoint = commander.motor_speed(plan.sample(k * dt), measured_length)
                command_ns = now_ns
                bag.write(
                    topics.SPEED_COMMAND,
                    now_ns,
                    messages.serialize(
                        types['std_msgs/msg/Float64'](data=setpoint), 'std_msgs/msg/Float64'
                    ),
                )
            command = spec.excitation_amplitude * math.sin(2.0 * math.pi * frequency * k * dt)
            bag.write(
                topics.EXCITER_COMMAND,
                now_ns,
                messages.serialize(
                    types['std_msgs/msg/Float64'](data=command), 'std_msgs/msg/Float64'
                ),
            )
            age = (now_ns - command_ns) / NS_PER_S
            sample = rig.step_sample(
                motor_setpoint=setpoint, exciter_command=command, command_age=age
            )
            stamp_ns = START_NS + round(sample.time * NS_PER_S)
            if applied:
                inputs = messages.multiarray(
                    topics.APPLIED_INPUTS_LAYOUT, (stamp_ns / NS_PER_S, setpoint, command, age)
                )
                bag.write(
                    topics.APPLIED_INPUTS,
                    stamp_ns,
                    messages.serialize(inputs, topics.MESSAGE_TYPES[topics.APPLIED_INPUTS]),
                )
            vector = types['geometry_msgs/msg/Vector3']
            imu = types['sensor_msgs/msg/Imu'](
                header=messages.header(stamp_ns, FRAME_ID),
                orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=unknown,
                angular_velocity=vector(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=unknown,
                linear_acceleration=vector(*sample.measured),
                linear_acceleration_covariance=covariance,
            )
            bag.write(topics.IMU, stamp_ns, messages.serialize(imu, 'sensor_msgs/msg/Imu'))
            if sample.number % JOINT_STATES_EVERY == 0:
                joint = types['sensor_msgs/msg/JointState'](
                    header=messages.header(stamp_ns, ''),
                    name=[JOINT_NAME],
                    position=np.array([sample.sheave_angle]),
                    velocity=np.array([sample.sheave_speed]),
                    effort=np.array([sample.sheave_torque]),
                )
                bag.write(
                    topics.JOINT_STATES,
                    stamp_ns,
                    messages.serialize(joint, 'sensor_msgs/msg/JointState'),
                )
                measured_length = sample.length
            if sample.number % ROPE_STATE_EVERY == 0:
                rope = rig.rope_snapshot()
                head = [
                    stamp_ns / NS_PER_S, sample.time, sample.length, sample.speed,
                    sample.acceleration, sample.jerk, sample.excitation,
                    sample.excitation_velocity, sample.excitation_acceleration,
                    sample.motor_setpoint, sample.exciter_command, rope.sensor_displacement,
                    sample.transverse_acceleration, rope.top_tension_change, rope.energy,
                ]  # fmt: skip
                state = messages.multiarray(
                    labels, head + list(rope.q) + list(rope.q_dot) + list(rope.natural_frequencies)
                )
                bag.write(
                    topics.ROPE_STATE,
                    stamp_ns,
                    messages.serialize(state, topics.MESSAGE_TYPES[topics.ROPE_STATE]),
                )
    return count


def build_parser() -> argparse.ArgumentParser:
    """--out-dir and the scenarios to write."""
    parser = argparse.ArgumentParser(
        prog='reference_bags',
        description='Run the paper scenarios on the ROS-free rig (seed 0, own controller) and '
        'write one bag each: ' + ', '.join(SCENARIOS) + '.',
    )
    parser.add_argument('--out-dir', type=Path, default=Path('bags'), help='folder of the bags')
    parser.add_argument(
        'scenarios', nargs='*', choices=(*SCENARIOS, []), help='which (default: all four)'
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: `python -m hoist_rig_sim.tools.reference_bags`."""
    options = build_parser().parse_args(argv)
    try:
        for name in options.scenarios or SCENARIOS:
            path = options.out_dir / name
            count = write_scenario(scenario(name), path)
            print(f'reference_bags: {name}: {count} IMU samples -> {path}')
    except HoistRigSimError as error:
        print(f'ERROR: {error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
