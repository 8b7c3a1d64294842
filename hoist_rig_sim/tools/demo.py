"""`demo`: the whole rig in one process, one run, recorded, then summarised from the recording.

Nodes on one executor: `rig_simulator`, `vfd_controller` (two down - pause - up cycles),
`signal_generator` and `mcap_recorder`. Cycle 1 is forced: the rope starts at rest and the
exciter runs at the first natural frequency of the mid-travel length, to show the passage
through resonance on the way down and up (the amplitude grows fastest where the slowly varying
first frequency crosses the excitation frequency). The exciter stops at the top between the
cycles; cycle 2 is free, with the vibration left by cycle 1, to show the energy lost going down
and gained going up. When the plan is over, the bag is read back and what it holds is printed.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
import sys

import numpy as np
from numpy.typing import NDArray
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from hoist_rig_sim.analysis import Recording, Run, envelope, find_runs, read_recording
from hoist_rig_sim.control.motion_plan import build_cycle_plan
from hoist_rig_sim.model.errors import HoistRigSimError
from hoist_rig_sim.nodes._rig_parameters import rig_parameter_specs, rig_parameters_from_node
from hoist_rig_sim.nodes.mcap_recorder import McapRecorder
from hoist_rig_sim.nodes.rig_simulator import RigSimulator
from hoist_rig_sim.nodes.signal_generator import SignalGenerator
from hoist_rig_sim.nodes.vfd_controller import VfdController
from hoist_rig_sim.tools.paper_figures import crossing_frequency

INITIAL_WAIT_S = 1.0
PAUSE_S = 2.0
CYCLES = 2
END_MARGIN_S = 1.0
# The exciter interpolates its command linearly: 200 Hz carries a ~10 Hz sine and keeps the
# one process's executor light enough that the recorder loses nothing.
GENERATOR_RATE_HZ = 200.0
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Scenario:
    """Timing and excitation of the demonstration, on the simulation clock."""

    plan_duration: float  # s
    excitation_end: float  # s, middle of the pause between the two cycles
    excitation_frequency: float  # Hz
    excitation_amplitude: float  # m


def build_parser() -> argparse.ArgumentParser:
    """Options of the demonstration; ROS arguments after --ros-args apply to every node."""
    parser = argparse.ArgumentParser(
        prog='demo',
        description=__doc__.split('\n\n')[0] if __doc__ else None,
        epilog='ROS arguments after --ros-args (e.g. --params-file config/steel_rope.yaml) '
        'apply to every node.',
    )
    parser.add_argument(
        '--real-time-factor',
        type=float,
        default=1.0,
        help='simulated seconds per wall second, in (0, 1]; below 1 all nodes run on the '
        "simulator's /clock. Faster is refused: the controller and the recorder share this "
        'process and would fall behind the simulation',
    )
    parser.add_argument(
        '--bag', type=Path, help='bag folder to write; default bags/demo_YYYYmmdd-HHMMSS'
    )
    parser.add_argument(
        '--excitation-amplitude',
        type=float,
        default=3e-5,
        help='exciter amplitude of cycle 1 (m); the paper: 5e-4, which makes the undamped '
        'rope leave the accelerometer range after resonance',
    )
    return parser


def plan_scenario(simulator: RigSimulator, amplitude: float) -> Scenario:
    """The scenario for the simulator's parameters."""
    params = rig_parameters_from_node(simulator, rig_parameter_specs())
    plan = build_cycle_plan(
        params.travel, initial_wait=INITIAL_WAIT_S, pause=PAUSE_S, cycles=CYCLES
    )
    names = [segment.name for segment in plan.segments]
    between_cycles = plan.segments[names.index('up') + 1]  # the pause at the top
    return Scenario(
        plan_duration=plan.duration,
        excitation_end=between_cycles.start_time + 0.5 * PAUSE_S,
        excitation_frequency=crossing_frequency(params),
        excitation_amplitude=amplitude,
    )


def create_nodes(options: argparse.Namespace, bag: Path) -> tuple[list[Node], Scenario]:
    """The four nodes, configured for one demonstration run."""
    sim_time = options.real_time_factor != 1.0
    common = [Parameter('use_sim_time', value=sim_time)]
    simulator = RigSimulator(
        parameter_overrides=[
            Parameter('real_time_factor', value=options.real_time_factor),
        ]
    )
    scenario = plan_scenario(simulator, options.excitation_amplitude)
    controller = VfdController(
        parameter_overrides=[
            *common,
            Parameter('cycles', value=CYCLES),
            Parameter('initial_wait', value=INITIAL_WAIT_S),
            Parameter('pause', value=PAUSE_S),
        ]
    )
    generator = SignalGenerator(
        parameter_overrides=[
            *common,
            Parameter('amplitude', value=scenario.excitation_amplitude),
            Parameter('frequency', value=scenario.excitation_frequency),
            Parameter('duration', value=scenario.excitation_end),
            Parameter('publish_rate', value=GENERATOR_RATE_HZ),
        ]
    )
    recorder = McapRecorder(parameter_overrides=[*common, Parameter('bag_path', value=str(bag))])
    return [recorder, simulator, controller, generator], scenario


def run_until(executor: SingleThreadedExecutor, clock_node: Node, end_time: float) -> None:
    """Spin until the clock of `clock_node` has advanced `end_time` seconds from now."""
    done = Future()
    start_ns: list[int] = []

    def check() -> None:
        now_ns = clock_node.get_clock().now().nanoseconds
        if not start_ns:
            start_ns.append(now_ns)
        if now_ns - start_ns[0] >= end_time * 1e9:
            done.set_result(True)

    timer = clock_node.create_timer(0.05, check)
    executor.spin_until_future_complete(done)
    clock_node.destroy_timer(timer)


def summarise(recording: Recording, scenario: Scenario) -> list[str]:
    """What the bag holds: counts, sample spacing, energy per run, resonance passages."""
    lines = ['messages recorded:']
    lines += [f'  {topic:32s} {count:7d}' for topic, count in sorted(recording.counts.items())]
    spacing = np.diff(recording.imu_stamp_ns)
    if len(spacing):
        lines.append(
            f'IMU: {len(recording.imu_stamp_ns)} samples, stamp spacing '
            f'{spacing.min() / 1e6:.3f} .. {spacing.max() / 1e6:.3f} ms'
        )
    rope = recording.rope
    t, energy, speed = rope['t'], rope['energy'], rope['v']
    displacement = rope['y_sensor']
    first_frequency = rope['f_1']
    travel = float(np.ptp(rope['l']))
    for run in find_runs(speed, length=rope['l'], min_distance=0.5 * travel):
        forced = t[run.start] < scenario.excitation_end
        e0, e1 = energy[run.start], energy[run.stop]
        lines.append(
            f'{"forced" if forced else "free":6s} {run.direction:4s} '
            f't = {t[run.start]:6.2f} .. {t[run.stop]:6.2f} s, '
            f'l = {rope["l"][run.start]:.3f} -> {rope["l"][run.stop]:.3f} m: vibration energy '
            f'{e0 * 1e3:.4g} -> {e1 * 1e3:.4g} mJ ({100 * (e1 - e0) / e0:+.0f} %)'
        )
        if forced:
            resonance = resonance_line(t, displacement, first_frequency, run, scenario)
            lines.append('       ' + resonance)
    return lines


def resonance_line(
    t: FloatArray, y: FloatArray, first_frequency: FloatArray, run: Run, scenario: Scenario
) -> str:
    """When f_1 crosses the excitation frequency, and when the sensor amplitude grows fastest."""
    span = slice(run.start, run.stop + 1)
    detuning = first_frequency[span] - scenario.excitation_frequency
    crossings = np.flatnonzero(np.diff(np.sign(detuning)))
    amplitude = envelope(t[span], y[span], 0.5)
    growth = run.start + int(np.argmax(np.gradient(amplitude, t[span])))
    crossed = f't = {t[run.start + crossings[0]]:.2f} s' if len(crossings) else 'never'
    return (
        f'f_1 crosses {scenario.excitation_frequency:.2f} Hz at {crossed}; the amplitude 0.5 m '
        f'above the car grows fastest at t = {t[growth]:.2f} s, '
        f'{amplitude[0] * 1e3:.3f} -> {amplitude[-1] * 1e3:.3f} mm over the run'
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim demo`."""
    args = list(sys.argv if argv is None else argv)
    parser = build_parser()
    options = parser.parse_args(remove_ros_args(args)[1:])
    if not 0.0 < options.real_time_factor <= 1.0:
        parser.error(f'--real-time-factor must lie in (0, 1], got {options.real_time_factor}')
    bag = options.bag or Path('bags') / datetime.now().strftime('demo_%Y%m%d-%H%M%S')
    rclpy.init(args=args)
    executor = SingleThreadedExecutor()
    nodes: list[Node] = []
    code = 0
    try:
        nodes, scenario = create_nodes(options, bag)
        for node in nodes:
            executor.add_node(node)
        print(f'demo: {CYCLES} cycles, {scenario.plan_duration:.1f} s of simulated time, '
              f'recording into {bag}', flush=True)  # fmt: skip
        run_until(executor, nodes[1], scenario.plan_duration + END_MARGIN_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except HoistRigSimError as error:
        print(f'ERROR: {error}', file=sys.stderr)
        code = 1
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()  # the recorder finishes the bag here
        executor.shutdown()
        rclpy.try_shutdown()
    if code == 0:
        print('\n'.join(summarise(read_recording(bag), scenario)))
    return code


if __name__ == '__main__':
    sys.exit(main())
